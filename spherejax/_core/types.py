"""jaxtyping aliases used across spherejax."""

from jaxtyping import Array, ArrayLike, Bool, Complex, Float, Int

Scalar = Float[Array, ""]
ScalarLike = Float[ArrayLike, ""]
State = Float[Array, " d"]
"""A model's state, in its `state_names`' order (d = len(model.state_names)): e.g. (rho, rhodot,
phi, phidot) of the paper's model, (x, xdot, y, ydot[, spin]) of a RollingBall."""
STATE_NAMES = ("rho", "rhodot", "phi", "phidot")
"""The names of the paper's model's state components, in its order."""
States = Float[Array, "*batch d"]
Coords = Float[Array, "2"]
"""Generalised coordinates q = (rho, phi) or their rates."""

__all__ = [
    "Array",
    "ArrayLike",
    "Bool",
    "Complex",
    "Float",
    "Int",
    "Scalar",
    "ScalarLike",
    "State",
    "States",
    "STATE_NAMES",
]

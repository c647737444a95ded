"""jaxtyping aliases used across spherejax."""

from jaxtyping import Array, ArrayLike, Bool, Complex, Float, Int

Scalar = Float[Array, ""]
ScalarLike = Float[ArrayLike, ""]
State = Float[Array, "4"]
"""A state (rho, rhodot, phi, phidot) in the paper's order."""
STATE_NAMES = ("rho", "rhodot", "phi", "phidot")
"""The names of a state's components, in the paper's order."""
States = Float[Array, "*batch 4"]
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

"""Moving surfaces: a surface z = f(x, y) turning rigidly about the vertical axis.

`Rotating(surface, omega)` turns counter-clockwise (seen from above) at omega rad/s; at angle
theta its height at the lab point (x, y) is f(R(-theta) (x, y)), and at t = 0 it is the surface
given. A ball on it keeps its state in the lab frame, with the surface's angle theta as one more
state component (driven at the rate omega). The rolling constraint is taken relative to the
surface: the ball's material point at the contact has the velocity U = omega e_z x p of the
surface's material point p there, and U's rate is omega e_z x dp/dt (docs/models.md, "Moving
surfaces").
"""

from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp

from .._core.checks import check_parameter
from .._core.types import Array, ArrayLike, Bool, Float, Scalar
from .height_field import AbstractHeightField, Revolution
from .profiles import AbstractSurface, _as_float_array


class Turned(AbstractHeightField):
    """The height field `base` turned by `angle` about the vertical axis: f(R(-angle) (x, y))."""

    base: AbstractHeightField
    angle: Scalar

    def _body(self, x: Scalar, y: Scalar) -> tuple[Scalar, Scalar]:
        cos, sin = jnp.cos(self.angle), jnp.sin(self.angle)
        return x * cos + y * sin, y * cos - x * sin

    def height(self, x: Scalar, y: Scalar) -> Scalar:
        return self.base.height(*self._body(x, y))

    def in_domain(self, x: Scalar, y: Scalar) -> Bool[Array, ""]:
        return self.base.in_domain(*self._body(x, y))

    def domain_margin(self, x: Scalar, y: Scalar) -> Scalar:
        return self.base.domain_margin(*self._body(x, y))

    def prepared(self) -> "Turned":
        return Turned(self.base.prepared(), self.angle)


class SurfaceMotion(NamedTuple):
    """The surface's motion at the contact: its velocity U, U's rate, and the turning rate."""

    velocity: Float[Array, "3"]
    acceleration: Float[Array, "3"]
    omega: Scalar


class Rotating(eqx.Module):
    """A surface turning about the vertical axis at `omega` rad/s, counter-clockwise seen from
    above; at t = 0 it is the surface given.

    **Arguments:**
    - `surface`: a height field z = f(x, y) (`Paraboloid`, `HeightField`, `Revolution`,
      `GridSurface`), or a profile z = f(rho) (`PowerSurface`, ...), taken as its `Revolution`.
    - `omega`: the turning rate, rad/s (negative: clockwise).

    A `RollingBall` on it has the state (x, xdot, y, ydot[, spin], surface_angle) in the lab.
    """

    surface: AbstractHeightField
    omega: Float[Array, "*batch"]

    def __init__(self, surface: AbstractHeightField | AbstractSurface, omega: ArrayLike):
        if isinstance(surface, AbstractSurface):
            surface = Revolution(surface)
        if not isinstance(surface, AbstractHeightField):
            raise ValueError(
                "Rotating needs a surface such as sj.Paraboloid(a, b) or sj.Revolution(profile), "
                f"got {type(surface).__name__}."
            )
        self.surface = surface
        self.omega = _as_float_array(omega, "omega", "Rotating")

    def __check_init__(self):
        check_parameter("Rotating", "omega", self.omega, "finite", lambda v: True)

    def parameter_units(self) -> dict[str, str]:
        """The turning rate's unit and the turned surface's, by path ("surface.a")."""
        inner = {f"surface.{path}": unit for path, unit in self.surface.parameter_units().items()}
        return {"omega": "rad/s"} | inner

    def at(self, angle: Scalar) -> Turned:
        """The height field in the lab when the surface has turned by `angle`."""
        return Turned(self.surface, angle)

    def velocity(self, point: Array) -> Float[Array, "3"]:
        """omega e_z x point: the velocity of the turning frame at `point` (or, given a rate,
        that rate turned; only the horizontal part of `point` matters)."""
        return self.omega * jnp.stack([-point[1], point[0], jnp.zeros_like(self.omega)])

    def motion(self, contact_rate: Float[Array, "2"], contact: Float[Array, "2"]) -> SurfaceMotion:
        """U = omega e_z x p and dU/dt = omega e_z x dp/dt at the contact p."""
        return SurfaceMotion(self.velocity(contact), self.velocity(contact_rate), self.omega)

    def prepared(self) -> "Rotating":
        return Rotating(self.surface.prepared(), self.omega)

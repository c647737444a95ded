"""AbstractRollingModel: what the rolling models share, declared once.

A rolling model's centre is a function c(q) of two generalized coordinates q (and of a moving
surface's angle, a driven coordinate last), with state (q0, q0dot, q1, q1dot), then the spin and
the angle where the model has them.
The mechanics in `rolling` are written against the nine members declared here: `rolling`,
`radius`, `coordinates`, `centre`, `normal`, `centre_height`, `speed_squared`, `normal_parts`
and `surface_motion`. The observables that follow from them (speed, energies, contact forces)
are written here once for every rolling model.
"""

import abc

import equinox as eqx

from .._core.checks import safe_sqrt
from .._core.types import Array, Float, Scalar
from .._surfaces.rotating import SurfaceMotion
from . import rolling as _rolling
from .abstract import AbstractModel


class AbstractRollingModel(AbstractModel):
    """A body rolling without slipping, its centre c(q) a function of two coordinates.

    **Fields every rolling model has:** those of `AbstractModel`, `rolling` ("rubber" or
    "marble"), `resistance_speed` and `radius` (0 for point contact).
    """

    rolling: eqx.AbstractVar[str]
    resistance_speed: eqx.AbstractVar[Array]
    radius: eqx.AbstractVar[Array]

    @abc.abstractmethod
    def coordinates(self, y: Array) -> tuple[Array, Array]:
        """(q, qdot) of a state: the two free coordinates and their rates, driven ones last."""

    @abc.abstractmethod
    def centre(self, q: Array) -> Float[Array, "3"]:
        """The centre (x, y, z) at q."""

    @abc.abstractmethod
    def normal(self, q: Array) -> Float[Array, "3"]:
        """The surface's upward unit normal at the contact q."""

    @abc.abstractmethod
    def centre_height(self, q: Array) -> Scalar:
        """The z of the centre alone (cheaper inside the equations of motion)."""

    @abc.abstractmethod
    def speed_squared(self, q: Array, qdot: Array) -> Scalar:
        """|v|^2 of the centre."""

    @abc.abstractmethod
    def normal_parts(self, q: Array, qdot: Array) -> tuple[Scalar, Scalar]:
        """(a.n, n_z): the normal part of the centre's acceleration, and the normal's z."""

    @abc.abstractmethod
    def surface_motion(self, q: Array, qdot: Array) -> SurfaceMotion | None:
        """The surface's velocity and its rate at the contact; None on a fixed surface."""

    @property
    def has_spin(self) -> bool:
        return self.rolling == "marble"

    def observable(self, name: str, y: Array) -> Scalar:
        """The model's method `name` (a key of `observables`) at y."""
        if name not in self.observables:
            raise ValueError(f"{name!r} is not an observable of {type(self).__name__}.")
        return getattr(self, name)(y)

    def length_scale(self, scales: Array) -> Scalar:
        """The scale of the first coordinate, a length (rho or the contact's x)."""
        return scales[0]

    def lagrangian(self, q: Array, qdot: Array) -> Scalar:
        """L = m (1 + k) |v|^2 / 2 - m g z of the centre, eq. (13)."""
        return _rolling.lagrangian(self, q, qdot)

    def acceleration(self, y: Array) -> Float[Array, "3"]:
        """The acceleration of the centre in space, a = J qddot + (dJ/dt) qdot."""
        return _rolling.acceleration(self, y)

    def position(self, y: Array) -> Float[Array, "3"]:
        """The centre (x, y, z)."""
        return self.centre(self.coordinates(y)[0])

    def unit_normal(self, y: Array) -> Float[Array, "3"]:
        """The upward unit normal at the contact."""
        return self.normal(self.coordinates(y)[0])

    def speed(self, y: Array) -> Scalar:
        """|v|, the speed of the centre."""
        return safe_sqrt(self.speed_squared(*self.coordinates(y)))

    def kinetic_energy(self, y: Array) -> Scalar:
        """T = m (1 + k) |v|^2 / 2, eq. (9); the marble adds m k spin^2 / 2."""
        return _rolling.kinetic_energy(self, y)

    def normal_force(self, y: Array) -> Scalar:
        """The physical normal force N = m (a.n + g n_z); negative means the body would leave."""
        return _rolling.normal_force(self, *self.coordinates(y))

    def friction_force(self, y: Array) -> Scalar:
        """|f|, the static friction that rolling without slipping requires."""
        return _rolling.friction_force(self, y)

    def summary_units(self) -> dict[str, str]:
        return dict(_rolling.SUMMARY_UNITS)

    def parameter_units(self) -> dict[str, str]:
        surface = {f"surface.{path}": unit for path, unit in self.surface.parameter_units().items()}
        own = _rolling.PARAMETER_UNITS.items()
        return surface | {name: unit for name, unit in own if getattr(self, name) is not None}


def initialise(model: AbstractRollingModel, surface, drag, rolling: str, values: dict) -> None:
    """Set the fields every rolling model's constructor sets: the surface, the drag, the
    rolling kind and the physical parameters (`rolling.PARAMETERS`) as float arrays.

    **Arguments:** the model under construction; `values`, parameter name -> value.
    """
    model.surface, model.drag, model.rolling = surface, drag, rolling
    for name in _rolling.PARAMETERS:
        setattr(model, name, _rolling.as_parameter(values[name]))

"""AbstractModel: what simulate, sweep, the fits, Trajectory, plot and the command need of a model.

A model is an equinox module whose state is a flat vector named by `state_names`. It gives the
vector field of its equations of motion, the scales that make the state dimensionless, which
states are valid, the conditions that end its validity (lift-off, slip, singular points, the
domain's edge), the observables of a state (the centre's position, the unit normal, energies,
contact forces) and the summaries a sweep stores per trajectory.
"""

import abc

import equinox as eqx
import jax.numpy as jnp

from .._core.status import Status
from .._core.types import Array, Bool, Float, Scalar
from .drag import AbstractDrag


class AbstractModel(eqx.Module):
    """A rolling body's equations of motion and observables, on a flat state vector.

    Everything the kernel, sweeps, outcomes, fits, plots, exports and the command use of a model
    is declared here (docs/architecture.md, "The model contract"): they never check a concrete
    model's type, never read a state component by position and never probe for an attribute.

    **Properties:** `state_names` (the state's components, in order; the marble adds its spin),
    `observables` (name -> (units, description) of every quantity a `Trajectory` samples),
    `has_spin`, `polar`, `axisymmetric` and `outcome_words`.
    **Fields every model has:** `surface`, `k`, `g`, `m`, `drag`, `mu_static`,
    `rolling_resistance`.
    """

    surface: eqx.AbstractVar[eqx.Module]
    k: eqx.AbstractVar[Array]
    g: eqx.AbstractVar[Array]
    m: eqx.AbstractVar[Array]
    drag: eqx.AbstractVar[AbstractDrag | None]
    mu_static: eqx.AbstractVar[Array | None]
    rolling_resistance: eqx.AbstractVar[Array | None]

    @property
    @abc.abstractmethod
    def state_names(self) -> tuple[str, ...]:
        """The state's components, in order."""

    @property
    @abc.abstractmethod
    def observables(self) -> dict[str, tuple[str, str]]:
        """name -> (units, description) of every quantity a `Trajectory` samples."""

    @property
    @abc.abstractmethod
    def has_spin(self) -> bool:
        """Whether the state carries the spin about the normal (the marble's "spin")."""

    @property
    @abc.abstractmethod
    def polar(self) -> bool:
        """Whether the state is the polar (rho, rhodot, phi, phidot[, spin]) of an axisymmetric
        model, so that the orbit analysis (effective potential, turning points) applies."""

    @property
    @abc.abstractmethod
    def axisymmetric(self) -> bool:
        """Whether the model is unchanged by a rotation about the vertical axis."""

    @property
    @abc.abstractmethod
    def outcome_words(self) -> dict[Status, str]:
        """What each stop means physically, in words ("lifts off", "falls in", ...); SUCCESS
        has none (a row that reached t1 is bound, escaping or only "reaches t1")."""

    @abc.abstractmethod
    def observable(self, name: str, y: Array) -> Scalar:
        """The observable `name` (a key of `observables`) of one state."""

    @abc.abstractmethod
    def vector_field(self, t: Scalar, y: Array, args=None) -> Array:
        """dy/dt, the diffrax signature; NaN where the state leaves the surface's domain."""

    @abc.abstractmethod
    def natural_scales(self, y: Array) -> Array:
        """Positive scales of each state component from the problem at y (no gradient)."""

    @abc.abstractmethod
    def valid_state(self, y: Array) -> Bool[Array, ""]:
        """Whether y is a finite state inside the surface's domain."""

    @abc.abstractmethod
    def stops(self) -> tuple:
        """The model's own stop conditions (`_events.Stop`), contact stops first."""

    @abc.abstractmethod
    def domain_margin(self, y: Array) -> Scalar:
        """Positive inside the surface's domain, zero at its edge (1 where there is none)."""

    @abc.abstractmethod
    def steepness(self, y: Array) -> Scalar:
        """|slope| of the surface under the body (a solve stops where it passes 1e4)."""

    @abc.abstractmethod
    def prepared(self) -> "AbstractModel":
        """The same model with anything a solve reuses at every step computed once (a height
        map's spline coefficients); called at the start of every solve, under its trace."""

    @abc.abstractmethod
    def length_scale(self, scales: Array) -> Scalar:
        """The length among the state's `natural_scales` (that of the contact's position)."""

    @abc.abstractmethod
    def fit_margin(self, y: Array) -> Scalar:
        """Positive while the body touches the surface at one point only (1 for point contact)."""

    @abc.abstractmethod
    def position(self, y: Array) -> Float[Array, "3"]:
        """The centre (x, y, z) of the body."""

    @abc.abstractmethod
    def contact_point(self, y: Array) -> Float[Array, "3"]:
        """The contact point (x, y, z) on the surface (the centre for point contact)."""

    @abc.abstractmethod
    def polar_state(self, y: Array) -> Float[Array, "4"]:
        """(rho, rhodot, phi, phidot) of the contact point about the vertical axis."""

    @abc.abstractmethod
    def unit_normal(self, y: Array) -> Float[Array, "3"]:
        """The surface's upward unit normal at the contact."""

    @abc.abstractmethod
    def speed(self, y: Array) -> Scalar:
        """|v|, the speed of the centre."""

    @abc.abstractmethod
    def kinetic_energy(self, y: Array) -> Scalar:
        """Translation plus rotation."""

    @abc.abstractmethod
    def potential_energy(self, y: Array) -> Scalar:
        """m g z of the centre."""

    @abc.abstractmethod
    def angular_momentum(self, y: Array) -> Scalar:
        """L_z about the vertical axis through the origin."""

    @abc.abstractmethod
    def normal_force(self, y: Array) -> Scalar:
        """The physical normal force N = m (a.n + g n_z); negative means the body would leave."""

    @abc.abstractmethod
    def friction_force(self, y: Array) -> Scalar:
        """The magnitude of the static friction that rolling without slipping requires."""

    @abc.abstractmethod
    def summaries(self, y0: Array, states: Array) -> dict[str, Scalar]:
        """A sweep's per-trajectory summaries over states (T, d) that may hold NaN rows."""

    @abc.abstractmethod
    def summary_units(self) -> dict[str, str]:
        """The units of each entry of `summaries`, in the same order."""

    @abc.abstractmethod
    def parameter_units(self) -> dict[str, str]:
        """The unit of each scalar parameter by its path ("k": "1", "surface.a": "1/m"); a
        path not named has no unit the model knows (a `HeightField`'s own parameters)."""

    def energy(self, y: Array) -> Scalar:
        """E = T + V, conserved without drag."""
        return self.kinetic_energy(y) + self.potential_energy(y)

    @property
    def event_capacity(self) -> int:
        """The most transitions between contact modes a solve records: 0 for a model with one
        mode, solved in one go; an `AbstractHybridModel` is solved one mode at a time."""
        return 0


class AbstractHybridModel(AbstractModel):
    """A model with contact modes, solved one segment per mode (`_solve/segments.py`).

    A segment integrates a packed state of the model's own (`start` makes one from a state,
    `user_state` turns it back) until its first stop; the first stops of a segment's `stops()`
    are transitions, which `transition` maps across, and the model's own `stops()` follow.
    """

    @abc.abstractmethod
    def start(self, y: Array) -> tuple:
        """(mode, packed state, slip direction) of a start at the state y."""

    @abc.abstractmethod
    def segment(self, mode, u: Array, anchor: Array, present: Array | None = None):
        """What the kernel integrates in `mode` from the packed state u (the members of a
        model `SolveSetup` uses: `prepared`, `natural_scales`, `stops`, `vector_field`,
        `length_scale`); `present` (one flag per mode) says which modes some element of the
        batch is in (None: `mode` alone)."""

    @abc.abstractmethod
    def transition(self, u: Array, mode, anchor: Array, which) -> tuple:
        """(mode, packed state, slip direction, recorded event code or -1) across the
        segment's transition stop `which` at u."""

    @abc.abstractmethod
    def user_state(self, u: Array, mode) -> Array:
        """The state, in `state_names`' order, of a packed state in `mode`."""

    @abc.abstractmethod
    def energy_lost(self, u: Array) -> Scalar:
        """The energy lost up to the packed state u (dissipation and transitions)."""

    @abc.abstractmethod
    def record_summaries(self, record: dict) -> dict[str, Scalar]:
        """A sweep's per-row summaries of a solve's record of transitions (units in
        `summary_units`, after those of `summaries`)."""


def relative_energy_change(model: AbstractModel, y0: Array, states: Array) -> Array:
    """The largest |E - E0| over states (..., d), relative to T0 + |V0| at y0.

    Absolute where T0 + |V0| is 0; NaN states are skipped. Without drag it is the integration
    error, with drag the energy dissipated.
    """
    scale = jnp.abs(model.kinetic_energy(y0)) + jnp.abs(model.potential_energy(y0))
    scale = jnp.where(scale > 0, scale, 1.0)
    energies = per_state(model, model.energy, states)
    return jnp.nanmax(jnp.abs(energies - model.energy(y0))) / scale


def per_state(model: AbstractModel, method, ys: Array) -> Array:
    """Apply a model method of one state (d,) -> () to states of any batch shape (..., d)."""
    return jnp.vectorize(method, signature=f"({len(model.state_names)})->()")(ys)

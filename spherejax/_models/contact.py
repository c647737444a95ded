"""ContactBall: a rigid ball that rolls, slides, flies and bounces on any surface z = f(x, y).

State (x, y, z, vx, vy, vz, wx, wy, wz): the centre, its velocity and the angular velocity, in
the lab frame. A solve runs one segment per contact mode (`contact_segment`), each in its own
coordinates, and maps the state across every transition exactly (`contact_mechanics`): a slip
where the friction rolling needs reaches mu_static N, a grip where the slip stops, a lift-off
where N reaches 0 and an impact where the centre comes within one radius of the surface. The
derivation and the closed forms that test it are in docs/contact-modes.md.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._core.checks import check_parameter, concrete_values, safe_sqrt
from .._core.modes import Mode
from .._core.status import OUTCOME_WORDS, Status
from .._core.types import Array, ArrayLike, Bool, Float, Scalar
from .._surfaces.height_field import AbstractHeightField, Revolution
from . import contact_mechanics as laws
from . import rolling as _rolling
from .abstract import AbstractHybridModel, relative_energy_change
from .ball import RollingBall
from .contact_geometry import (
    CONTACT_OBSERVABLES,
    LOST,
    STATE_NAMES,
    contact_rates,
    energy,
    gap,
    lab_of,
    length_and_speed,
    rolling_lab,
    speed_scale,
)
from .contact_segment import ContactSegment
from .drag import AbstractDrag
from .stops import BALL_VALIDITY_STOPS

CONTACT_PARAMETER_UNITS = {
    "radius": "m", "mu_kinetic": "1", "restitution": "1", "landing_speed": "m/s",
}  # fmt: skip


class ContactBall(AbstractHybridModel):
    """A rigid ball (I = k m r^2) that rolls, slides, flies and bounces on a height field.

    **Arguments:**
    - `surface`: an `AbstractHeightField` (`HeightField`, `Paraboloid`, `Revolution`,
      `GridSurface`).
    - `radius`: r > 0.
    - `k`, `g`, `m`: as for `RollingBall`. k = 0 (a point mass) needs no friction to roll, so
      it never slides; its spin carries no energy and follows the rolling constraint.
    - `mu_static`: None is unbounded friction (the ball never slides); `mu_kinetic`: the
      sliding friction, None for mu_static, at most mu_static.
    - `restitution`: e in [0, 1], Newton's law on the contact point's normal velocity.
    - `rolling`: "marble" (free spin about the normal) or "rubber" (that spin set to 0 at a
      grip or a sticking impact, its energy lost).
    - `drag`: air drag on the centre, in every mode (as for `RollingBall`).
    - `rolling_resistance`, `resistance_speed`: a force -mu_rr N v / sqrt(|v|^2 + v_r^2) on the
      centre while it touches (rolling or sliding), as for `RollingBall`.
    - `landing_speed`: a rebound at most this fast stays in contact (None: 1e-3 sqrt(g r)).
    - `max_events`: the most transitions a solve records; more stop it with MAX_EVENTS.
    """

    surface: AbstractHeightField
    k: Float[Array, "*batch"]
    g: Float[Array, "*batch"]
    m: Float[Array, "*batch"]
    radius: Float[Array, "*batch"]
    mu_static: Float[Array, "*batch"] | None
    mu_kinetic: Float[Array, "*batch"] | None
    restitution: Float[Array, "*batch"]
    landing_speed: Float[Array, "*batch"]
    drag: AbstractDrag | None
    rolling_resistance: Float[Array, "*batch"] | None
    resistance_speed: Float[Array, "*batch"]
    rolling: str = eqx.field(static=True)
    max_events: int = eqx.field(static=True)

    def __init__(
        self,
        surface: AbstractHeightField,
        *,
        radius: ArrayLike,
        k: ArrayLike = 0.4,
        g: ArrayLike = 1.0,
        m: ArrayLike = 1.0,
        mu_static: ArrayLike | None = None,
        mu_kinetic: ArrayLike | None = None,
        restitution: ArrayLike = 0.0,
        rolling: str = "marble",
        drag: AbstractDrag | None = None,
        rolling_resistance: ArrayLike | None = None,
        resistance_speed: ArrayLike = 1e-3,
        landing_speed: ArrayLike | None = None,
        max_events: int = 64,
    ):
        self.surface, self.drag, self.rolling = surface, drag, rolling
        self.rolling_resistance = _rolling.as_parameter(rolling_resistance)
        self.resistance_speed = jnp.asarray(resistance_speed, dtype=float)
        self.k, self.g, self.m = (jnp.asarray(v, dtype=float) for v in (k, g, m))
        self.radius = jnp.asarray(radius, dtype=float)
        self.mu_static = _rolling.as_parameter(mu_static)
        kinetic = mu_static if mu_kinetic is None else mu_kinetic
        self.mu_kinetic = _rolling.as_parameter(kinetic)
        self.restitution = jnp.asarray(restitution, dtype=float)
        if landing_speed is None:
            landing_speed = 1e-3 * jnp.sqrt(self.g * self.radius)
        self.landing_speed = jnp.asarray(landing_speed, dtype=float)
        if int(max_events) != max_events or int(max_events) < 1:
            raise ValueError(
                f"ContactBall: max_events must be a positive integer, got {max_events}."
            )
        self.max_events = int(max_events)

    def __check_init__(self):
        if not isinstance(self.surface, AbstractHeightField):
            raise ValueError(
                "ContactBall needs a surface z = f(x, y) such as sj.Paraboloid(a, b), "
                f"sj.HeightField(fn), sj.Revolution(profile) or sj.GridSurface, got "
                f"{type(self.surface).__name__}."
            )
        _rolling.check_rolling("ContactBall", self.rolling)
        _rolling.check_rolling_parameters(self, "ContactBall", unbounded_friction=False)
        check_parameter("ContactBall", "radius", self.radius, "> 0", lambda v: v > 0)
        check_parameter("ContactBall", "restitution", self.restitution, "in [0, 1]",
                        lambda v: (v >= 0) & (v <= 1))  # fmt: skip
        check_parameter("ContactBall", "landing_speed", self.landing_speed, ">= 0",
                        lambda v: v >= 0)  # fmt: skip
        if self.mu_static is None and self.mu_kinetic is not None:
            raise ValueError("ContactBall: mu_kinetic needs a finite mu_static.")
        if self.mu_kinetic is not None:
            check_parameter("ContactBall", "mu_kinetic", self.mu_kinetic, ">= 0", lambda v: v >= 0)
            kinetic, static = concrete_values(self.mu_kinetic), concrete_values(self.mu_static)
            if kinetic is not None and static is not None and (kinetic > static).any():
                raise ValueError(
                    f"ContactBall: mu_kinetic={kinetic} exceeds mu_static={static}; kinetic "
                    "friction is at most static friction."
                )

    @property
    def event_capacity(self) -> int:
        """The most transitions a solve records: `max_events`."""
        return self.max_events

    @property
    def rolling_ball(self) -> RollingBall:
        """The `RollingBall` whose equations a rolling segment integrates."""
        return RollingBall(self.surface, self.k, self.g, self.m, self.drag, radius=self.radius,
                           rolling=self.rolling, mu_static=self.mu_static,
                           rolling_resistance=self.rolling_resistance,
                           resistance_speed=self.resistance_speed)  # fmt: skip

    # -- the contract ------------------------------------------------------------------------

    @property
    def state_names(self) -> tuple[str, ...]:
        return STATE_NAMES

    @property
    def observables(self) -> dict[str, tuple[str, str]]:
        return dict(CONTACT_OBSERVABLES)

    @property
    def has_spin(self) -> bool:
        """True: the state holds the whole angular velocity."""
        return True

    @property
    def polar(self) -> bool:
        return False

    @property
    def axisymmetric(self) -> bool:
        return isinstance(self.surface, Revolution)

    @property
    def outcome_words(self) -> dict[Status, str]:
        return OUTCOME_WORDS | {Status.SINGULAR: "leaves the domain or meets a wall"}

    def parameter_units(self) -> dict[str, str]:
        surface = {f"surface.{path}": unit for path, unit in self.surface.parameter_units().items()}
        own = _rolling.PARAMETER_UNITS | CONTACT_PARAMETER_UNITS
        return surface | {
            name: unit for name, unit in own.items() if getattr(self, name) is not None
        }

    def observable(self, name: str, y: Array) -> Scalar:
        if name not in self.observables:
            raise ValueError(f"{name!r} is not an observable of ContactBall.")
        if name in STATE_NAMES:
            return y[STATE_NAMES.index(name)]
        return getattr(self, name)(y)

    def from_rolling(self, y: ArrayLike) -> Array:
        """The ContactBall state of a `RollingBall` state (contact x, xdot, y, ydot[, spin])
        on the same surface with the same radius (no spin about the normal without one)."""
        y = jnp.asarray(y, dtype=float)
        if y.ndim not in (1, 2) or y.shape[-1] not in (4, 5):
            raise ValueError(f"from_rolling takes (x, xdot, y, ydot[, spin]), got shape {y.shape}.")
        marble = RollingBall(self.surface, self.k, self.g, self.m, radius=self.radius,
                             rolling="marble")  # fmt: skip

        def one(state):
            spin = state[4] if state.shape[0] == 5 else jnp.zeros(())
            centre, velocity, r_omega = rolling_lab(marble, jnp.append(state[:4], spin))
            return jnp.concatenate([centre, velocity, r_omega / self.radius])

        return jnp.vectorize(one, signature=f"({y.shape[-1]})->(9)")(y)

    # -- between the user's state and the packed one ----------------------------------------

    def lab(self, y: Array) -> tuple:
        """(centre, velocity, r omega) of a state."""
        return y[0:3], y[3:6], self.radius * y[6:9]

    def user_state(self, u: Array, mode) -> Array:
        """The state (centre, velocity, omega) of a packed state in `mode`."""
        centre, velocity, spin = lab_of(self.rolling_ball, u, mode)
        return jnp.concatenate([centre, velocity, spin / self.radius])

    def start(self, y: Array):
        """(mode, packed state, slip direction) of a start: flying above the surface or moving
        away from it, otherwise put in contact (`contact_mechanics.enter_contact`)."""
        ball = self.rolling_ball
        lab = self.lab(y)
        _, flying, p = self.touching(y)
        entry = laws.enter_contact(self, lab, p, 0.0)
        mode = jnp.where(flying, Mode.FLYING, entry[0])
        flown = jnp.concatenate([*lab, jnp.zeros(1)])
        state = jnp.where(flying, flown, entry[1])
        return (
            mode,
            state.at[LOST].set(energy(ball, lab) - energy(ball, lab_of(ball, state, mode))),
            entry[2],
        )

    def touching(self, y: Array) -> tuple[Array, Array, Array]:
        """(inside or moving into the surface, flying, the contact point below) of a state."""
        ball = self.rolling_ball
        centre, velocity, spin = self.lab(y)
        distance, p = gap(ball, centre)
        tolerance = laws.ENTRY_TOLERANCE
        normal_speed = velocity @ ball.normal(p)
        speed = tolerance * speed_scale(self, velocity, spin)
        flying = (distance > tolerance * self.radius) | (normal_speed > speed)
        inside = (distance < -tolerance * self.radius) | (~flying & (normal_speed < -speed))
        return inside, flying, p

    # -- solving -----------------------------------------------------------------------------

    def segment(self, mode, u: Array, anchor: Array, present: Array | None = None):
        """The `ContactSegment` the kernel integrates from the packed state u in `mode`."""
        return ContactSegment(self, mode, u, anchor, present)

    def transition(self, u: Array, mode, anchor: Array, which):
        """(mode, packed state, slip direction, `ContactEvent` or -1) across the transition
        stop `which` (`contact_mechanics.transition`)."""
        return laws.transition(self, u, mode, anchor, which)

    def vector_field(self, t: Scalar, y: Array, args=None) -> Array:
        """dy/dt of the mode a start at y enters (`start`), the diffrax signature."""
        mode, u, anchor = self.start(y)
        rate = self.segment(mode, u, anchor).vector_field(t, u)
        return jax.jvp(lambda v: self.user_state(v, mode), (u,), (rate,))[1]

    def natural_scales(self, y: Array) -> Float[Array, " d"]:
        """(L, L, L, V, V, V, V / r, V / r, V / r): L the centre's distance from the vertical
        axis (at least r), V the largest of the speeds and sqrt(g L)."""
        length, speed = length_and_speed(self, self.lab(y))
        scales = jnp.concatenate([jnp.full(3, length), jnp.full(3, speed),
                                  jnp.full(3, speed / self.radius)])  # fmt: skip
        return jax.lax.stop_gradient(jnp.where(jnp.isfinite(scales), scales, 1.0))

    def valid_state(self, y: Array) -> Bool[Array, ""]:
        """Finite, over the surface's domain, and neither inside the surface nor touching it
        and moving into it."""
        finite = jnp.all(jnp.isfinite(y))
        inside, _, p = self.touching(jnp.where(finite, y, 0.0))
        return finite & self.surface.in_domain(p[0], p[1]) & ~inside

    def stops(self) -> tuple:
        """The validity stops (a near-vertical wall, the domain's edge, a radius that does not
        fit); the transitions are a segment's own (`contact_segment`)."""
        return BALL_VALIDITY_STOPS

    def prepared(self) -> "ContactBall":
        return eqx.tree_at(lambda m: m.surface, self, self.surface.prepared())

    def length_scale(self, scales: Array) -> Scalar:
        return scales[0]

    # -- observables -------------------------------------------------------------------------

    def nearest(self, y: Array) -> Array:
        """The surface point (x, y) below the centre that the ball touches in contact (the
        nearest surface point there; `contact_geometry.offset_point`)."""
        return gap(self.rolling_ball, y[0:3])[1]

    def _rolling_at(self, y: Array) -> Array:
        """The contact (x, 0, y, 0) of a state, for the surface's properties there."""
        p = self.nearest(y)
        return jnp.stack([p[0], 0.0, p[1], 0.0])

    def domain_margin(self, y: Array) -> Scalar:
        return self.rolling_ball.domain_margin(self._rolling_at(y))

    def steepness(self, y: Array) -> Scalar:
        return self.rolling_ball.steepness(self._rolling_at(y))

    def fit_margin(self, y: Array) -> Scalar:
        return self.rolling_ball.fit_margin(self._rolling_at(y))

    def position(self, y: Array) -> Float[Array, "3"]:
        return y[0:3]

    def contact_point(self, y: Array) -> Float[Array, "3"]:
        p = self.nearest(y)
        return jnp.stack([p[0], p[1], self.surface.height(p[0], p[1])])

    def contact_x(self, y: Array) -> Scalar:
        return self.contact_point(y)[0]

    def contact_y(self, y: Array) -> Scalar:
        return self.contact_point(y)[1]

    def contact_z(self, y: Array) -> Scalar:
        return self.contact_point(y)[2]

    def gap(self, y: Array) -> Scalar:
        return gap(self.rolling_ball, y[0:3])[0]

    def polar_state(self, y: Array) -> Float[Array, "4"]:
        """(rho, rhodot, phi, phidot) of the contact point below the centre and its rate."""
        p = self.nearest(y)
        pdot = contact_rates(self.rolling_ball, p, y[3:6])
        return self.rolling_ball.polar_state(jnp.stack([p[0], pdot[0], p[1], pdot[1]]))

    def unit_normal(self, y: Array) -> Float[Array, "3"]:
        return self.rolling_ball.normal(self.nearest(y))

    def speed(self, y: Array) -> Scalar:
        return safe_sqrt(y[3:6] @ y[3:6])

    def kinetic_energy(self, y: Array) -> Scalar:
        return energy(self.rolling_ball, self.lab(y)) - self.potential_energy(y)

    def potential_energy(self, y: Array) -> Scalar:
        return self.m * self.g * y[2]

    def angular_momentum(self, y: Array) -> Scalar:
        """L_z of the centre's motion and of the spin about the vertical."""
        orbital = self.m * (y[0] * y[4] - y[1] * y[3])
        return orbital + self.k * self.m * self.radius**2 * y[8]

    def normal_force(self, y: Array) -> Scalar:
        """N of the mode a start at y enters (0 in flight)."""
        return laws.forces_at(self, *self.start(y))[0]

    def friction_force(self, y: Array) -> Scalar:
        """The friction rolling needs, or mu_k N sliding (0 in flight)."""
        return laws.forces_at(self, *self.start(y))[1]

    def summaries(self, y0: Array, states: Float[Array, "T d"]) -> dict[str, Scalar]:
        """rho_min, rho_max (the centre's distance from the vertical axis), z_min (of the centre)
        and the relative change of the mechanical energy (the energy lost, without error)."""
        distance = jnp.hypot(states[:, 0], states[:, 1])
        return {
            "rho_min": jnp.nanmin(distance),
            "rho_max": jnp.nanmax(distance),
            "z_min": jnp.nanmin(states[:, 2]),
            "energy_drift": relative_energy_change(self, y0, states),
        }

    def energy_lost(self, u: Array) -> Scalar:
        return u[LOST]

    def record_summaries(self, record: dict) -> dict[str, Scalar]:
        """The number of impacts, and the time and centre (x, y) of the first lift-off and of the
        first landing after it (`contact_mechanics.transition_summaries`)."""
        return laws.transition_summaries(record)

    def summary_units(self) -> dict[str, str]:
        events = {f"first_{name}_{axis}": unit for name in ("liftoff", "landing")
                  for axis, unit in (("t", "s"), ("x", "m"), ("y", "m"))}  # fmt: skip
        return dict(_rolling.SUMMARY_UNITS) | {"impacts": "1"} | events

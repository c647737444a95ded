"""RollingBall: a ball of any radius rolling without slipping on any surface z = f(x, y).

State (x, xdot, y, ydot[, spin]): the contact point's horizontal coordinates and their rates, in
the lab frame. The upward unit normal at the contact is n = (-f_x, -f_y, 1) / sqrt(1 + |grad f|^2)
and the centre is c = p + r n, with p = (x, y, f(x, y)): it moves on the parallel surface at
distance r, which shares its normals with the surface. "rubber" rolling (no slip, no spin about
n) makes the rotational energy k m |v|^2 / 2, so the centre moves as a particle of inertia
m (1 + k) on that parallel surface (the derivation from Newton–Euler is in docs/models.md); the
equations of motion come from its Lagrangian by autodiff (`rolling`). "marble" rolling
(classical, free spin about n) adds the spin s = r (omega . n) as a fifth state; its coupling to
the motion does not contain r, so it stays O(1) as r -> 0 (Routh's problem, docs/models.md). A
ball whose radius reaches a principal radius of curvature of a concave part would touch at two
points: the solve stops there with BALL_DOES_NOT_FIT. On a `Rotating` surface the state ends with
the surface's angle, a driven coordinate of the embedding c(x, y, angle), and the rolling
constraint is taken relative to the surface (`rotating`, docs/models.md "Moving surfaces").
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._core.checks import check_parameter, safe_sqrt
from .._core.status import OUTCOME_WORDS, Status
from .._core.types import Array, ArrayLike, Bool, Float, Scalar
from .._surfaces.height_field import AbstractHeightField, Revolution
from .._surfaces.rotating import Rotating, SurfaceMotion
from . import rolling as _rolling
from .abstract import relative_energy_change
from .drag import AbstractDrag
from .rolling_model import AbstractRollingModel, initialise
from .stops import BALL_VALIDITY_STOPS, contact_stops

BALL_OBSERVABLES = {
    "contact_x": ("m", "x of the contact point (the state's x)"),
    "contact_y": ("m", "y of the contact point (the state's y)"),
    "contact_z": ("m", "height of the contact point on the surface"),
    "xdot": ("m/s", "rate of the contact point's x"),
    "ydot": ("m/s", "rate of the contact point's y"),
    "x": ("m", "x of the ball's centre"),
    "y": ("m", "y of the ball's centre"),
    "z": ("m", "height of the ball's centre"),
    "speed": ("m/s", "speed |v| of the centre"),
    "kinetic_energy": ("J", "kinetic energy m (1 + k) |v|^2 / 2"),
    "potential_energy": ("J", "potential energy m g z of the centre"),
    "energy": ("J", "total energy E = T + V"),
    "angular_momentum": ("kg m^2/s", "L_z = m (x v_y - y v_x) of the centre"),
    "normal_force": ("N", "physical normal force m (a.n + g n_z); < 0 would leave the surface"),
    "friction_force": ("N", "static friction that rolling requires, k m |a_t|"),
}
"""Every sampled quantity of a rubber RollingBall's Trajectory: name -> (units, description);
the marble adds its spin, a turning surface the Jacobi integral."""
JACOBI_OBSERVABLE = {
    "surface_angle": ("rad", "the angle the surface has turned by (the state's last component)"),
    "jacobi_integral": (
        "J",
        "the co-rotating frame's energy m (1 + k) |w|^2 / 2 + m k s_rel^2 / 2 + m g z "
        "- m omega^2 (x^2 + y^2) / 2, conserved without dissipation",
    ),
}
"""The observables a ball on a `Rotating` surface adds: its driven angle and the Jacobi integral."""


class RollingBall(AbstractRollingModel):
    """A ball of mass m, radius r and inertia k m r^2 rolling without slipping on z = f(x, y).

    **Arguments:**
    - `surface`: an `AbstractHeightField`: `HeightField`, `Paraboloid`, `Revolution`,
      `GridSurface`; or a `Rotating` one, whose angle ends the state.
    - `k`, `g`, `m`, `drag`, `mu_static`, `rolling_resistance`, `resistance_speed`: as for
      `RollingSphere`.
    - `radius`: r >= 0 (0: point contact, the paper's idealisation).
    - `rolling`: "rubber" (no spin about the normal, the paper's model; state (x, xdot, y,
      ydot)) or "marble" (classical rolling with free spin; state (x, xdot, y, ydot, spin), spin
      = r (omega . n) a speed that stays finite as r -> 0).
    """

    surface: AbstractHeightField | Rotating
    k: Float[Array, "*batch"]
    g: Float[Array, "*batch"]
    m: Float[Array, "*batch"]
    drag: AbstractDrag | None
    radius: Float[Array, "*batch"]
    rolling: str = eqx.field(static=True)
    mu_static: Float[Array, "*batch"] | None
    rolling_resistance: Float[Array, "*batch"] | None
    resistance_speed: Float[Array, "*batch"]

    def __init__(
        self,
        surface: AbstractHeightField | Rotating,
        k: ArrayLike = 0.4,
        g: ArrayLike = 1.0,
        m: ArrayLike = 1.0,
        drag: AbstractDrag | None = None,
        *,
        radius: ArrayLike = 0.0,
        rolling: str = "rubber",
        mu_static: ArrayLike | None = None,
        rolling_resistance: ArrayLike | None = None,
        resistance_speed: ArrayLike = 1e-3,
    ):
        values = dict(k=k, g=g, m=m, mu_static=mu_static, rolling_resistance=rolling_resistance)
        initialise(self, surface, drag, rolling, values | dict(resistance_speed=resistance_speed))
        self.radius = jnp.asarray(radius, dtype=float)

    def __check_init__(self):
        if not isinstance(self.surface, AbstractHeightField | Rotating):
            raise ValueError(
                "RollingBall needs a surface z = f(x, y) such as sj.Paraboloid(a, b), "
                "sj.HeightField(fn), sj.Revolution(profile) or sj.Rotating(surface, omega), got "
                f"{type(self.surface).__name__}."
            )
        _rolling.check_rolling("RollingBall", self.rolling)
        if self.moving and self.rolling_resistance is not None:
            raise ValueError(
                "RollingBall: rolling_resistance on a Rotating surface is not implemented (it "
                "would act on the velocity relative to the surface); leave it None."
            )
        check_parameter("RollingBall", "radius", self.radius, ">= 0", lambda v: v >= 0)
        _rolling.check_rolling_parameters(self, "RollingBall")

    @property
    def moving(self) -> bool:
        """Whether the surface moves (a `Rotating` one)."""
        return isinstance(self.surface, Rotating)

    @property
    def state_names(self) -> tuple[str, ...]:
        names = _rolling.state_names(("x", "xdot", "y", "ydot"), self.rolling)
        return names + ("surface_angle",) if self.moving else names

    @property
    def observables(self) -> dict[str, tuple[str, str]]:
        base = _rolling.observables(BALL_OBSERVABLES, self.rolling)
        return {**base, **JACOBI_OBSERVABLE} if self.moving else base

    def parameter_units(self) -> dict[str, str]:
        return super().parameter_units() | {"radius": "m"}

    @property
    def polar(self) -> bool:
        """False: the state is Cartesian (`polar_state` gives the contact's polar view)."""
        return False

    @property
    def axisymmetric(self) -> bool:
        """Whether the surface is a `Revolution` (turning or not)."""
        surface = self.surface.surface if self.moving else self.surface
        return isinstance(surface, Revolution)

    @property
    def outcome_words(self) -> dict[Status, str]:
        """SINGULAR is the edge of the height field's domain or a near-vertical wall (a ball
        that leaves a map outwards does not fall in)."""
        return OUTCOME_WORDS | {Status.SINGULAR: "leaves the domain or meets a wall"}

    def contact_point(self, y: Array) -> Float[Array, "3"]:
        """(x, y, f(x, y)) of the contact point, in the lab frame."""
        q = self.coordinates(y)[0]
        return jnp.stack([q[0], q[1], self.field(q).height(q[0], q[1])])

    def contact_x(self, y: Array) -> Scalar:
        return y[0]

    def contact_y(self, y: Array) -> Scalar:
        return y[2]

    def contact_z(self, y: Array) -> Scalar:
        return self.contact_point(y)[2]

    def polar_state(self, y: Array) -> Float[Array, "4"]:
        """(rho, rhodot, phi, phidot) of the contact point (rhodot, phidot 0 on the axis)."""
        x, xdot, y_, ydot = y[0], y[1], y[2], y[3]
        rho = jnp.hypot(x, y_)
        safe = jnp.where(rho > 0, rho, 1.0)
        rhodot = (x * xdot + y_ * ydot) / safe
        return jnp.stack([rho, rhodot, jnp.arctan2(y_, x), (x * ydot - y_ * xdot) / safe**2])

    # -- the embedding: contact point, normal, centre ---------------------------------------------

    def coordinates(self, y: Array) -> tuple[Array, Array]:
        """(q, qdot): (x, y) and their rates, with the surface's angle and rate when it moves."""
        q, qdot = _rolling.split(y)
        if not self.moving:
            return q, qdot
        return jnp.append(q, y[-1]), jnp.append(qdot, self.surface.omega)

    def field(self, q: Array) -> AbstractHeightField:
        """The height field under the ball, turned to the angle q[2] on a moving surface."""
        return self.surface.at(q[2]) if self.moving else self.surface

    def normal(self, q: Array) -> Float[Array, "3"]:
        """The upward unit normal at the contact q = (x, y[, angle])."""
        fx, fy = self.field(q).gradient(q[0], q[1])
        return jnp.stack([-fx, -fy, jnp.ones_like(fx)]) / jnp.sqrt(1 + fx**2 + fy**2)

    def centre(self, q: Array) -> Float[Array, "3"]:
        """c = (x, y, f(x, y)) + r n."""
        contact = jnp.stack([q[0], q[1], self.field(q).height(q[0], q[1])])
        return contact + self.radius * self.normal(q)

    def surface_motion(self, q: Array, qdot: Array) -> SurfaceMotion | None:
        """The surface's velocity U and its rate at the contact; None on a fixed surface."""
        return self.surface.motion(qdot[:2], q[:2]) if self.moving else None

    def centre_height(self, q: Array) -> Scalar:
        """The z of the centre, f(x, y) + r n_z."""
        return self.centre(q)[2]

    def speed_squared(self, q: Array, qdot: Array) -> Scalar:
        """|v|^2 of the centre, |c'(q) qdot|^2."""
        velocity = jax.jvp(self.centre, (q,), (qdot,))[1]
        return velocity @ velocity

    def normal_parts(self, q: Array, qdot: Array) -> tuple[Scalar, Scalar]:
        """(a.n, n_z): the tangential part of a is J qddot, so a.n = n . (dJ/dt) qdot."""
        normal = self.normal(q)
        return normal @ _rolling.curvature_acceleration(self, q, qdot), normal[2]

    def vector_field(self, t: Scalar, y: Array, args=None) -> Array:
        """dy/dt for y = (x, xdot, y, ydot[, spin]), the diffrax signature; NaN off the domain."""
        del t, args
        return _vector_field(self, y)

    def _vector_field(self, y: Array) -> Array:
        return _rolling.interleaved_field(self, y, self._field_at(y).in_domain(y[0], y[2]))

    def _field_at(self, y: Array) -> AbstractHeightField:
        return self.field(self.coordinates(y)[0])

    # -- observables -----------------------------------------------------------------------------

    def potential_energy(self, y: Array) -> Scalar:
        return self.m * self.g * self.position(y)[2]

    def angular_momentum(self, y: Array) -> Scalar:
        """L_z = m (c_x v_y - c_y v_x) of the centre (m rho^2 phidot on a surface of revolution
        with r = 0, the paper's eq. 19)."""
        q, qdot = self.coordinates(y)
        centre, velocity = jax.jvp(self.centre, (q,), (qdot,))
        return self.m * (centre[0] * velocity[1] - centre[1] * velocity[0])

    def jacobi_integral(self, y: Array) -> Scalar:
        """The energy in the frame turning with the surface (docs/models.md)."""
        return _rolling.jacobi_integral(self, y)

    # -- validity and scales ---------------------------------------------------------------------

    def principal_curvatures(self, y: Array) -> Float[Array, "2"]:
        """The surface's principal curvatures at the contact, largest first (> 0 concave up):
        the eigenvalues of G^-1 B, G = I + grad f grad f^T, B = Hessian / sqrt(det G)."""
        field = self._field_at(y)
        gradient, hessian = field.gradient(y[0], y[2]), field.hessian(y[0], y[2])
        det_g = 1 + gradient @ gradient
        shape = (hessian - jnp.outer(gradient, gradient @ hessian) / det_g) / jnp.sqrt(det_g)
        mean = 0.5 * jnp.trace(shape)
        gaussian = jnp.linalg.det(hessian) / det_g**2
        split = safe_sqrt(jnp.maximum(mean**2 - gaussian, 0.0))
        return jnp.stack([mean + split, mean - split])

    def fit_margin(self, y: Array) -> Scalar:
        """1 - r kappa_max: positive while the ball touches at one point only."""
        return 1 - self.radius * self.principal_curvatures(y)[0]

    def valid_state(self, y: Array) -> Bool[Array, ""]:
        return jnp.all(jnp.isfinite(y)) & self._field_at(y).in_domain(y[0], y[2])

    def domain_margin(self, y: Array) -> Scalar:
        return self._field_at(y).domain_margin(y[0], y[2])

    def steepness(self, y: Array) -> Scalar:
        return safe_sqrt(jnp.sum(self._field_at(y).gradient(y[0], y[2]) ** 2))

    def stops(self) -> tuple:
        """Lift-off (and slip with mu_static), then a vertical wall, the domain's edge and the
        radius of curvature."""
        return contact_stops(self) + BALL_VALIDITY_STOPS

    def natural_scales(self, y: Array) -> Float[Array, " d"]:
        """Scales `(L, L w, L, L w[, L w][, 1])`: L the contact's distance from the origin (else
        the radius of curvature, else 1), w the largest of speed / L, the gravitational
        frequencies and a moving surface's rate; a surface's angle is in radians."""
        kappa = jnp.abs(self.principal_curvatures(y)[0])
        distance = jnp.sqrt(y[0] ** 2 + y[2] ** 2)
        fallback = jnp.where(jnp.isfinite(kappa) & (kappa > 0), 1 / kappa, 1.0)
        length = jnp.where(distance > 0, distance, fallback)
        length = jnp.where(jnp.isfinite(length) & (length > 0), length, 1.0)
        curvature_rate = safe_sqrt(
            self.g * jnp.where(jnp.isfinite(kappa), kappa, 0.0) / (1 + self.k)
        )
        if self.moving:
            curvature_rate = jnp.maximum(curvature_rate, jnp.abs(self.surface.omega))
        speed = jnp.sqrt(y[1] ** 2 + y[3] ** 2)
        rate = _rolling.rate_scale(self, length, speed, self.steepness(y), curvature_rate)
        scales = _rolling.spin_scale(
            self, jnp.stack([length, length * rate, length, length * rate])
        )
        if self.moving:
            scales = jnp.append(scales, jnp.ones_like(length))
        return jax.lax.stop_gradient(jnp.where(jnp.isfinite(scales), scales, 1.0))

    def prepared(self) -> "RollingBall":
        """The model with the surface's evaluation prepared (a height map's spline)."""
        return eqx.tree_at(lambda m: m.surface, self, self.surface.prepared())

    def summaries(self, y0: Array, states: Float[Array, "T d"]) -> dict[str, Scalar]:
        """rho_min, rho_max (the contact's distance from the vertical axis), z_min (of the
        centre) and the relative energy change."""
        distance = jnp.sqrt(states[:, 0] ** 2 + states[:, 2] ** 2)
        heights = jax.vmap(self.position)(states)[:, 2]
        return {
            "rho_min": jnp.nanmin(distance),
            "rho_max": jnp.nanmax(distance),
            "z_min": jnp.nanmin(heights),
            "energy_drift": relative_energy_change(self, y0, states),
        }


# Traced once per model structure and reused at every call site of a solve.
_vector_field = eqx.filter_jit(RollingBall._vector_field)

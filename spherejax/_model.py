"""The rolling-sphere model: its Lagrangian (eq. 13), energies, vector field and contact forces.

Point contact (sphere radius r -> 0, so the centre follows the surface) and no spin about the
surface normal: the "rubber ball" rolling model, in which the sphere moves tangentially as a
particle of inertia m(1 + k). A marble that may spin freely about the normal (classical rolling)
differs at O(1) even as r -> 0 (Routh's problem); this model does not describe that.

Contact forces. Newton along the upward unit normal n gives the physical normal force
N = m (a.n + g n_z), where a.n depends only on the velocity and the surface's curvature. The static
friction that rolling needs is f = -k m a_t (the tangential part of the acceleration). The paper's
Lagrange multiplier of eq. (61) is the constraint force of a particle of inertia m(1 + k) in every
direction, m ((1 + k) a.n + g n_z): it is not the force the surface exerts, and the two differ by
k m a.n. Both are reported; the physical N decides lift-off (N < 0) and slip (|f| > mu_s N).
"""

import warnings

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._drag import AbstractDrag
from ._mechanics import euler_lagrange_accelerations
from ._surface import AbstractSurface
from ._types import Array, ArrayLike, Bool, Coords, Float, Scalar, State


def concrete_values(value) -> np.ndarray | None:
    """The value as a NumPy array, or None while it is being traced."""
    if isinstance(value, jax.core.Tracer):
        return None
    return np.asarray(value)


def _check_parameter(name: str, value, allowed: str, ok) -> None:
    concrete = concrete_values(value)
    if concrete is None:
        return
    concrete = np.atleast_1d(concrete)
    bad = ~np.isfinite(concrete) | ~np.broadcast_to(ok(concrete), concrete.shape)
    if np.any(bad):
        shown = concrete[bad][0]
        where = f" (one of {int(bad.sum())} bad values out of {concrete.size})" * (bad.size > 1)
        raise ValueError(
            f"RollingSphere: {name}={shown}{where} is not allowed; {name} must be {allowed}."
        )


def _safe_sqrt(x: Array) -> Array:
    """sqrt with a finite gradient at 0 (zero there)."""
    positive = x > 0
    return jnp.where(positive, jnp.sqrt(jnp.where(positive, x, 1.0)), 0.0)


class RollingSphere(eqx.Module):
    """A sphere of mass m and moment of inertia k m r^2 rolling without slipping on a surface.

    **Arguments:**
    - `surface`: an `AbstractSurface`, e.g. `PowerSurface(a, h, n)` (eq. 3).
    - `k`: the inertia factor, I = k m r^2 (eq. 7); physical values lie in [0, 2/3].
    - `g`: gravitational acceleration (>= 0), pointing along -z.
    - `m`: mass (> 0).
    - `drag`: an `AbstractDrag` such as `PowerSeriesDrag((c1, c2, ...))` (eq. 44), or None.
    - `mu_static`: the static friction coefficient; where |f| > mu_static N the solve stops
      with SLIP. None (default): never checked.
    - `rolling_resistance`: mu_r >= 0, a force -mu_r N v/|v| (not in the paper), coupled through
      the normal force. None (default): no resistance.
    - `resistance_speed`: below this speed the rolling resistance fades linearly,
      v / sqrt(|v|^2 + v0^2), so that a sphere coming to rest does not chatter (default 1e-3).
    """

    surface: AbstractSurface
    k: Float[Array, "*batch"]
    g: Float[Array, "*batch"]
    m: Float[Array, "*batch"]
    drag: AbstractDrag | None
    mu_static: Float[Array, "*batch"] | None
    rolling_resistance: Float[Array, "*batch"] | None
    resistance_speed: Float[Array, "*batch"]

    def __init__(
        self,
        surface: AbstractSurface,
        k: ArrayLike = 0.4,
        g: ArrayLike = 1.0,
        m: ArrayLike = 1.0,
        drag: AbstractDrag | None = None,
        *,
        mu_static: ArrayLike | None = None,
        rolling_resistance: ArrayLike | None = None,
        resistance_speed: ArrayLike = 1e-3,
    ):
        self.surface = surface
        self.k = jnp.asarray(k, dtype=float)
        self.g = jnp.asarray(g, dtype=float)
        self.m = jnp.asarray(m, dtype=float)
        self.drag = drag
        self.mu_static = None if mu_static is None else jnp.asarray(mu_static, dtype=float)
        self.rolling_resistance = (
            None if rolling_resistance is None else jnp.asarray(rolling_resistance, dtype=float)
        )
        self.resistance_speed = jnp.asarray(resistance_speed, dtype=float)

    def __check_init__(self):
        if not isinstance(self.surface, AbstractSurface):
            raise ValueError(
                f"RollingSphere needs an AbstractSurface such as sj.PowerSurface(a, h, n), got "
                f"{type(self.surface).__name__}."
            )
        if self.drag is not None and not isinstance(self.drag, AbstractDrag):
            raise ValueError("drag must be None or an AbstractDrag such as sj.PowerSeriesDrag.")
        for name, leaf in (("surface", self.surface), ("drag", self.drag)):
            for value in jax.tree.leaves(leaf):
                _check_parameter(f"{name} parameter", value, "finite", lambda v: True)
        if self.drag is not None:
            for value in jax.tree.leaves(self.drag):
                _check_parameter("drag coefficient", value, ">= 0", lambda v: v >= 0)
        _check_parameter("m", self.m, "> 0", lambda v: v > 0)
        _check_parameter("g", self.g, ">= 0", lambda v: v >= 0)
        _check_parameter(
            "k", self.k, "> -1 (physical spheres have 0 <= k <= 2/3)", lambda v: v > -1
        )
        if self.mu_static is not None:
            _check_parameter("mu_static", self.mu_static, ">= 0", lambda v: v >= 0)
        if self.rolling_resistance is not None:
            _check_parameter(
                "rolling_resistance", self.rolling_resistance, ">= 0", lambda v: v >= 0
            )
        _check_parameter("resistance_speed", self.resistance_speed, "> 0", lambda v: v > 0)
        k = concrete_values(self.k)
        if k is not None and (np.any(k < 0) or np.any(k > 2 / 3)):
            warnings.warn(
                f"k={k} lies outside the physical range 0 <= k <= 2/3 of a sphere's inertia.",
                stacklevel=3,
            )

    # -- the Lagrangian and its ingredients, in generalized coordinates q = (rho, phi) ------------

    def speed_squared(self, q: Coords, qdot: Coords) -> Scalar:
        """|v|^2 = (1 + f'^2) rhodot^2 + rho^2 phidot^2, eq. (11)."""
        rho, rhodot, phidot = q[0], qdot[0], qdot[1]
        slope = self.surface.slope(rho)
        return (1 + slope**2) * rhodot**2 + rho**2 * phidot**2

    def lagrangian(self, q: Coords, qdot: Coords) -> Scalar:
        """L = m (1 + k) |v|^2 / 2 - m g f(rho), eq. (13)."""
        kinetic = 0.5 * self.m * (1 + self.k) * self.speed_squared(q, qdot)
        return kinetic - self.m * self.g * self.surface.height(q[0])

    def damping(self, q: Coords, qdot: Coords) -> Scalar | None:
        """|F| / |v| of all dissipative forces (drag and rolling resistance); None without any."""
        if self.drag is None and self.rolling_resistance is None:
            return None
        speed_squared = self.speed_squared(q, qdot)
        total = jnp.zeros_like(speed_squared)
        if self.drag is not None:
            total = total + self.drag.damping(_safe_sqrt(speed_squared))
        if self.rolling_resistance is not None:
            normal = self._normal_force(q, qdot)
            regularised = jnp.sqrt(speed_squared + self.resistance_speed**2)
            total = total + self.rolling_resistance * normal / regularised
        return total

    def generalized_force(self, q: Coords, qdot: Coords) -> Coords | None:
        """Q = -(|F| / |v|) d(|v|^2 / 2)/d(qdot), eqs. (46)-(48); None without dissipation."""
        damping = self.damping(q, qdot)
        if damping is None:
            return None
        half_speed_squared = jax.grad(lambda v: 0.5 * self.speed_squared(q, v))
        return -damping * half_speed_squared(qdot)

    def accelerations(self, q: Coords, qdot: Coords) -> Coords:
        """(rhoddot, phiddot) from the Euler–Lagrange equations (eqs. 21-22, 50-51) by autodiff."""
        force = self.generalized_force(q, qdot)
        return euler_lagrange_accelerations(self.lagrangian, q, qdot, force)

    def vector_field(self, t: Scalar, y: State, args=None) -> State:
        """dy/dt for y = (rho, rhodot, phi, phidot), the diffrax signature.

        NaN off the surface's domain, so that an adaptive solver rejects any step that leaves it.
        """
        del t, args
        return _vector_field(self, y)

    def _vector_field(self, y: State) -> State:
        q, qdot = y[0::2], y[1::2]
        qddot = self.accelerations(q, qdot)
        field = jnp.stack([qdot[0], qddot[0], qdot[1], qddot[1]])
        return jnp.where(self.surface.in_domain(q[0]), field, jnp.nan)

    # -- the embedding in space and the contact forces -------------------------------------------

    def position(self, q: Coords) -> Float[Array, "3"]:
        """The sphere's centre (x, y, z) = (rho cos phi, rho sin phi, f(rho)), eqs. (3)-(4)."""
        rho, phi = q[0], q[1]
        return jnp.stack([rho * jnp.cos(phi), rho * jnp.sin(phi), self.surface.height(rho)])

    def unit_normal(self, q: Coords) -> Float[Array, "3"]:
        """The upward unit normal (-f' cos phi, -f' sin phi, 1) / sqrt(1 + f'^2)."""
        slope = self.surface.slope(q[0])
        return jnp.stack([-slope * jnp.cos(q[1]), -slope * jnp.sin(q[1]), 1.0]) / jnp.sqrt(
            1 + slope**2
        )

    def _curvature_acceleration(self, q: Coords, qdot: Coords) -> Float[Array, "3"]:
        """The part (dJ/dt) qdot of the acceleration a = J qddot + (dJ/dt) qdot, by two jvps."""

        def velocity(coords):
            return jax.jvp(self.position, (coords,), (qdot,))[1]

        return jax.jvp(velocity, (q,), (qdot,))[1]

    def _normal_parts(self, q: Coords, qdot: Coords) -> tuple[Scalar, Scalar]:
        """(a.n, n_z). J qddot is tangent, so a.n is the surface's second fundamental form on the
        velocity, (f'' rhodot^2 + f' rho phidot^2) / sqrt(1 + f'^2): velocity and curvature only.
        """
        rho, rhodot, phidot = q[0], qdot[0], qdot[1]
        slope, curvature = jax.jvp(self.surface.slope, (rho,), (jnp.ones_like(rho),))
        root = jnp.sqrt(1 + slope**2)
        return (curvature * rhodot**2 + slope * rho * phidot**2) / root, 1 / root

    def _normal_force(self, q: Coords, qdot: Coords) -> Scalar:
        a_normal, normal_z = self._normal_parts(q, qdot)
        return self.m * (a_normal + self.g * normal_z)

    def acceleration(self, y: State) -> Float[Array, "3"]:
        """The acceleration of the centre in space, a = J qddot + (dJ/dt) qdot."""
        q, qdot = y[0::2], y[1::2]
        qddot = self.accelerations(q, qdot)
        tangent = jax.jvp(self.position, (q,), (qddot,))[1]
        return tangent + self._curvature_acceleration(q, qdot)

    def normal_force(self, y: State) -> Scalar:
        """The physical normal force N = m (a.n + g n_z); negative means the sphere would leave."""
        return self._normal_force(y[0::2], y[1::2])

    def normal_force_paper(self, y: State) -> Scalar:
        """The paper's eq. (61), through the identity m ((1 + k) a.n + g n_z) (finite at f' = 0)."""
        a_normal, normal_z = self._normal_parts(y[0::2], y[1::2])
        return self.m * ((1 + self.k) * a_normal + self.g * normal_z)

    def friction_force(self, y: State) -> Scalar:
        """|f| = k m |a_t|, the static friction that rolling without slipping requires."""
        accel = self.acceleration(y)
        normal = self.unit_normal(y[0::2])
        tangential = accel - (accel @ normal) * normal
        return self.k * self.m * _safe_sqrt(tangential @ tangential)

    # -- observables of a state y = (rho, rhodot, phi, phidot) ------------------------------------

    def speed(self, y: State) -> Scalar:
        """|v|, the speed of the sphere's centre."""
        return _safe_sqrt(self.speed_squared(y[0::2], y[1::2]))

    def kinetic_energy(self, y: State) -> Scalar:
        """T = m (1 + k) |v|^2 / 2, eq. (9), translation plus rolling."""
        return 0.5 * self.m * (1 + self.k) * self.speed_squared(y[0::2], y[1::2])

    def potential_energy(self, y: State) -> Scalar:
        """V = m g f(rho), eqs. (5) and (12)."""
        return self.m * self.g * self.surface.height(y[0])

    def energy(self, y: State) -> Scalar:
        """E = T + V, conserved without drag."""
        return self.kinetic_energy(y) + self.potential_energy(y)

    def angular_momentum(self, y: State) -> Scalar:
        """L_z = m rho^2 phidot, eq. (19); conserved without drag (eq. 18)."""
        return self.m * y[0] ** 2 * y[3]

    def valid_state(self, y: State) -> Bool[Array, ""]:
        """Whether y is finite, with rho > 0 inside the surface's domain."""
        rho = y[0]
        return jnp.all(jnp.isfinite(y)) & (rho > 0) & self.surface.in_domain(rho)

    def natural_scales(self, y: State) -> Float[Array, "4"]:
        """Scales (L, L w, 1, w) of (rho, rhodot, phi, phidot) from the problem at y.

        L is the starting radius and w the largest of the angular rate, the radial rate and the
        gravitational frequency sqrt(g |f'| / ((1 + k) L)), so tolerances act on a dimensionless
        state (orbit 3 at 1e12 m is solved as accurately as orbit 5 at 100 m).
        """
        rho, rhodot, phidot = y[0], y[1], y[3]
        length = jnp.where(jnp.abs(rho) > 0, jnp.abs(rho), 1.0)
        slope = jnp.abs(self.surface.slope(rho))
        gravity_rate = _safe_sqrt(
            self.g * jnp.where(jnp.isfinite(slope), slope, 0.0) / ((1 + self.k) * length)
        )
        rate = jnp.maximum(jnp.maximum(jnp.abs(phidot), jnp.abs(rhodot) / length), gravity_rate)
        rate = jnp.where(jnp.isfinite(rate) & (rate > 0), rate, 1.0)
        scales = jnp.stack([length, length * rate, jnp.ones_like(rate), rate])
        return jax.lax.stop_gradient(jnp.where(jnp.isfinite(scales), scales, 1.0))


# Traced once per model structure and reused at every call site of a solve (each Runge–Kutta
# stage, the step guard, the event): tracing, not XLA, dominates a first solve's compile time.
_vector_field = eqx.filter_jit(RollingSphere._vector_field)

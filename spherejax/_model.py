"""The rolling-sphere model: its Lagrangian (eq. 13), energies, angular momentum and vector field.

Point contact (sphere radius r -> 0, so the centre follows the surface) and no spin about the
surface normal: the "rubber ball" rolling model, in which the sphere moves tangentially as a
particle of inertia m(1 + k). A marble that may spin freely about the normal (classical rolling)
differs at O(1) even as r -> 0 (Routh's problem); this model does not describe that.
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
    if not np.all(np.isfinite(concrete)) or not np.all(ok(concrete)):
        raise ValueError(
            f"RollingSphere: {name}={concrete} is not allowed; {name} must be {allowed}."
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
    """

    surface: AbstractSurface
    k: Float[Array, "*batch"]
    g: Float[Array, "*batch"]
    m: Float[Array, "*batch"]
    drag: AbstractDrag | None

    def __init__(
        self,
        surface: AbstractSurface,
        k: ArrayLike = 0.4,
        g: ArrayLike = 1.0,
        m: ArrayLike = 1.0,
        drag: AbstractDrag | None = None,
    ):
        self.surface = surface
        self.k = jnp.asarray(k, dtype=float)
        self.g = jnp.asarray(g, dtype=float)
        self.m = jnp.asarray(m, dtype=float)
        self.drag = drag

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

    def generalized_force(self, q: Coords, qdot: Coords) -> Coords | None:
        """Q = -(|F| / |v|) d(|v|^2 / 2)/d(qdot), eqs. (46)-(48); None without dissipation."""
        if self.drag is None:
            return None
        half_speed_squared = jax.grad(lambda v: 0.5 * self.speed_squared(q, v))
        speed = _safe_sqrt(self.speed_squared(q, qdot))
        return -self.drag.damping(speed) * half_speed_squared(qdot)

    def accelerations(self, q: Coords, qdot: Coords) -> Coords:
        """(rhoddot, phiddot) from the Euler–Lagrange equations (eqs. 21-22, 50-51) by autodiff."""
        force = self.generalized_force(q, qdot)
        return euler_lagrange_accelerations(self.lagrangian, q, qdot, force)

    def vector_field(self, t: Scalar, y: State, args=None) -> State:
        """dy/dt for y = (rho, rhodot, phi, phidot), the diffrax signature.

        NaN off the surface's domain, so that an adaptive solver rejects any step that leaves it.
        """
        del t, args
        q, qdot = y[0::2], y[1::2]
        qddot = self.accelerations(q, qdot)
        field = jnp.stack([qdot[0], qddot[0], qdot[1], qddot[1]])
        return jnp.where(self.surface.in_domain(q[0]), field, jnp.nan)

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
        state (DESIGN: orbit 3 at 1e12 m is solved as accurately as orbit 5 at 100 m).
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

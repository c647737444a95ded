"""The rubber ball's mechanics, shared by every model whose centre is a function c(q) of two
generalized coordinates q with state y = (q0, q0dot, q1, q1dot).

No slip and no spin about the normal make the rotational energy k m |v|^2 / 2, so the centre
moves on its surface as a particle of inertia m (1 + k) under gravity m g (eq. 13 of the paper,
and its generalisation in docs/models.md):

    L = m (1 + k) |c'(q) qdot|^2 / 2 - m g c_z(q).

Drag and rolling resistance act on the centre's velocity as the generalized force
Q = -(|F| / |v|) d(|v|^2 / 2)/d(qdot) (eqs. 46-48). A model supplies `centre`, `centre_height`
(its z alone, cheaper inside the equations of motion), `speed_squared` and `normal_parts` (a.n
and n_z); everything else is here.
"""

import warnings

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import check_parameter, concrete_values, safe_sqrt
from ._drag import AbstractDrag
from ._mechanics import euler_lagrange_accelerations
from ._types import Array, Float, Scalar

SUMMARY_UNITS = {"rho_min": "m", "rho_max": "m", "z_min": "m", "energy_drift": "1 (of T0 + |V0|)"}
"""The units of both models' sweep summaries (their distance from the vertical axis, the lowest
height and the relative energy change)."""
PARAMETERS = ("k", "g", "m", "mu_static", "rolling_resistance", "resistance_speed")
"""The physical parameters every rolling model holds, in its constructor's order."""


def as_parameter(value) -> Array | None:
    """A parameter as a float array (None stays None: the effect is off)."""
    return None if value is None else jnp.asarray(value, dtype=float)


def check_rolling_parameters(model, owner: str) -> None:
    """The value checks every rolling model shares (m > 0, g >= 0, k > -1, drag >= 0, ...)."""
    if model.drag is not None and not isinstance(model.drag, AbstractDrag):
        raise ValueError("drag must be None or an AbstractDrag such as sj.PowerSeriesDrag.")
    for name, leaf in (("surface", model.surface), ("drag", model.drag)):
        for value in jax.tree.leaves(leaf):
            check_parameter(owner, f"{name} parameter", value, "finite", lambda v: True)
    if model.drag is not None:
        for value in jax.tree.leaves(model.drag):
            check_parameter(owner, "drag coefficient", value, ">= 0", lambda v: v >= 0)
    check_parameter(owner, "m", model.m, "> 0", lambda v: v > 0)
    check_parameter(owner, "g", model.g, ">= 0", lambda v: v >= 0)
    check_parameter(
        owner, "k", model.k, "> -1 (physical spheres have 0 <= k <= 2/3)", lambda v: v > -1
    )
    for name in ("mu_static", "rolling_resistance"):
        if getattr(model, name) is not None:
            check_parameter(owner, name, getattr(model, name), ">= 0", lambda v: v >= 0)
    check_parameter(owner, "resistance_speed", model.resistance_speed, "> 0", lambda v: v > 0)
    k = concrete_values(model.k)
    if k is not None and (np.any(k < 0) or np.any(k > 2 / 3)):
        warnings.warn(
            f"k={k} lies outside the physical range 0 <= k <= 2/3 of a sphere's inertia.",
            stacklevel=4,
        )


def lagrangian(model, q: Array, qdot: Array) -> Scalar:
    """L = m (1 + k) |v|^2 / 2 - m g z of the centre, eq. (13)."""
    kinetic = 0.5 * model.m * (1 + model.k) * model.speed_squared(q, qdot)
    return kinetic - model.m * model.g * model.centre_height(q)


def normal_force(model, q: Array, qdot: Array) -> Scalar:
    """N = m (a.n + g n_z), Newton along the upward unit normal."""
    a_normal, normal_z = model.normal_parts(q, qdot)
    return model.m * (a_normal + model.g * normal_z)


def damping(model, q: Array, qdot: Array) -> Scalar | None:
    """|F| / |v| of all dissipative forces (drag and rolling resistance); None without any."""
    if model.drag is None and model.rolling_resistance is None:
        return None
    speed_squared = model.speed_squared(q, qdot)
    total = jnp.zeros_like(speed_squared)
    if model.drag is not None:
        total = total + model.drag.damping(safe_sqrt(speed_squared))
    if model.rolling_resistance is not None:
        regularised = jnp.sqrt(speed_squared + model.resistance_speed**2)
        total = total + model.rolling_resistance * normal_force(model, q, qdot) / regularised
    return total


def accelerations(model, q: Array, qdot: Array) -> Array:
    """qddot from the Euler–Lagrange equations with the dissipative force (eqs. 15, 45)."""
    rate = damping(model, q, qdot)
    force = None
    if rate is not None:
        half_speed_squared = jax.grad(lambda v: 0.5 * model.speed_squared(q, v))
        force = -rate * half_speed_squared(qdot)
    return euler_lagrange_accelerations(lambda a, b: lagrangian(model, a, b), q, qdot, force)


def interleaved_field(model, y: Array, in_domain) -> Array:
    """dy/dt for y = (q0, q0dot, q1, q1dot); NaN where `in_domain` is False."""
    q, qdot = y[0::2], y[1::2]
    qddot = accelerations(model, q, qdot)
    field = jnp.stack([qdot[0], qddot[0], qdot[1], qddot[1]])
    return jnp.where(in_domain, field, jnp.nan)


def curvature_acceleration(model, q: Array, qdot: Array) -> Float[Array, "3"]:
    """The part (dJ/dt) qdot of the centre's acceleration J qddot + (dJ/dt) qdot (two jvps)."""

    def velocity(coords):
        return jax.jvp(model.centre, (coords,), (qdot,))[1]

    return jax.jvp(velocity, (q,), (qdot,))[1]


def acceleration(model, y: Array) -> Float[Array, "3"]:
    """The acceleration of the centre in space."""
    q, qdot = y[0::2], y[1::2]
    qddot = accelerations(model, q, qdot)
    tangent = jax.jvp(model.centre, (q,), (qddot,))[1]
    return tangent + curvature_acceleration(model, q, qdot)


def friction_force(model, y: Array) -> Scalar:
    """|f| = k m |a_t|, the static friction that rolling without slipping requires."""
    accel = acceleration(model, y)
    normal = model.unit_normal(y)
    tangential = accel - (accel @ normal) * normal
    return model.k * model.m * safe_sqrt(tangential @ tangential)


def kinetic_energy(model, y: Array) -> Scalar:
    """T = m (1 + k) |v|^2 / 2, eq. (9): translation plus rolling."""
    return 0.5 * model.m * (1 + model.k) * model.speed_squared(y[0::2], y[1::2])


def rate_scale(model, length: Scalar, speed: Scalar, slope: Scalar, rate: Scalar) -> Scalar:
    """The largest of a given rate, speed / length and the gravitational frequency
    sqrt(g |slope| / ((1 + k) length)); 1 where none is positive and finite."""
    slope = jnp.where(jnp.isfinite(slope), jnp.abs(slope), 0.0)
    gravity_rate = safe_sqrt(model.g * slope / ((1 + model.k) * length))
    rate = jnp.maximum(jnp.maximum(jnp.abs(rate), speed / length), gravity_rate)
    return jnp.where(jnp.isfinite(rate) & (rate > 0), rate, 1.0)

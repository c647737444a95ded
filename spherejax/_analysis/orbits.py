"""Orbit analysis without integration: effective potential, turning points, periods, separatrices
and lift-off.

Without drag, E and L_z are conserved, and the radial motion obeys (eqs. 29-31 generalised)

    m (1 + k) (1 + f'^2) rhodot^2 / 2 = E - V_eff(rho),
    V_eff(rho) = (1 + k) L_z^2 / (2 m rho^2) + m g f(rho),

which is exact: the factor (1 + f'^2) only rescales time, so the turning points and the bound,
falling or escaping character follow from E - V_eff alone (`orbit_roots`: grids, bisection and
the limit at infinity), and periods, the apsidal angle and the time to lift-off are quadratures
(`orbit_quadrature`: E - V_eff factored into (rho - rho_min)(rho_max - rho) times a divided
difference, so that nothing cancels, down to circular orbits).

The marble (rolling="marble") exchanges L and its spin s along the meridian, linearly in
(L, s) with rho as the variable (Routh's reduction, `routh`): with L(rho), s(rho) from it,

    V_eff(rho) = (1 + k) m L(rho)^2 / (2 rho^2) + m k s(rho)^2 / 2 + m g f(rho),

and everything above holds with phidot = L(rho) / rho^2. Its separatrices are for a start
without spin.

Moving surfaces (`sj.Rotating`): Floquet multipliers of any model's motion over a period, by
the variational equations (`floquet_multipliers`, `floquet`), and the rotating saddle trap's
windows, in closed form from the co-rotating linearisation and by root finding on the Floquet
margins (`trap_windows`, `trap_edge`, `most_robust_rate`, `trap`).
"""

import enum
import warnings
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from .._caching.trace_cache import persistent_jit
from .._core.checks import concrete_values
from .._core.status import Status
from .._core.types import Array, ArrayLike
from .._models.polar import RollingSphere
from .._solve.simulate import simulate
from .floquet import Floquet as Floquet
from .floquet import floquet_multipliers as floquet_multipliers
from .orbit import Orbit, checked, start_state
from .orbit_quadrature import RadialPath, bound_integral, liftoff_along, liftoff_radius
from .orbit_roots import Thresholds, turning_radii
from .routh import Reduction, circular_spin_correction
from .trap import corotating_exponents as corotating_exponents
from .trap import corotating_matrix as corotating_matrix
from .trap import most_robust_rate as most_robust_rate
from .trap import stability_margins as stability_margins
from .trap import trap_edge as trap_edge
from .trap import trap_margin as trap_margin
from .trap import trap_windows as trap_windows


class Motion(enum.IntEnum):
    """The fate of a frictionless orbit: BOUND, FALLS (reaches the inner edge), ESCAPES, or
    LIFTS_OFF (the normal force reaches 0 on the way, eq. 62)."""

    BOUND = 0
    FALLS = 1
    ESCAPES = 2
    LIFTS_OFF = 3


INVALID_MOTION = -1
"""`classify`'s code for an invalid state under jit or vmap (where it cannot raise)."""


def effective_potential(model: RollingSphere, rho: ArrayLike, Lz: ArrayLike) -> Array:
    """V_eff(rho) = (1 + k) L_z^2 / (2 m rho^2) + m g f(rho), eq. (31) for any surface.

    The rubber ball's: a marble's L_z changes with rho (Routh's reduction), so its V_eff is a
    property of the orbit (`turning_points` and the quadratures use it)."""
    if model.has_spin:
        raise ValueError(
            "effective_potential(model, rho, Lz) is the rubber ball's; a marble's L_z is not "
            "conserved, so use turning_points, radial_period or apsidal_angle with its y0."
        )
    rho = jnp.asarray(rho, dtype=float)
    height = jnp.vectorize(model.surface.height)(rho)
    return (1 + model.k) * jnp.asarray(Lz) ** 2 / (
        2 * model.m * rho**2
    ) + model.m * model.g * height


def effective_potential_criterion(model: RollingSphere, rho: ArrayLike) -> Array:
    """f'(rho)^2, eq. (28): the radial inertia is that of a flat plane where it is << 1."""
    return jnp.vectorize(model.surface.slope)(jnp.asarray(rho, dtype=float)) ** 2


def reduced_momentum_and_spin(model: RollingSphere, y0: ArrayLike, rho: ArrayLike) -> Array:
    """(rho^2 phidot, spin) where the marble's frictionless orbit through y0 passes rho (Routh's
    reduction; any rho beyond the inner edge, reached or not)."""
    if not model.has_spin:
        raise ValueError("reduced_momentum_and_spin is for a RollingSphere with rolling='marble'.")
    return _reduced_momentum_and_spin(model, checked(model, y0), rho)


@persistent_jit
def _reduced_momentum_and_spin(model: RollingSphere, y0: Array, rho: ArrayLike) -> Array:
    reduction = Reduction.build(model, y0[0])
    at = lambda r: reduction.momentum_and_spin(r, y0[0] ** 2 * y0[3], y0[4])  # noqa: E731
    return jnp.vectorize(at, signature="()->(2)")(jnp.asarray(rho, dtype=float))


def turning_points(model: RollingSphere, y0: ArrayLike) -> tuple[Array, Array]:
    """(rho_min, rho_max) of the frictionless orbit through y0, from E - V_eff = 0.

    rho_min is nan where the sphere falls into the inner edge (a singular centre or the end of
    the surface's domain), rho_max is inf where it escapes (E above V_eff's barriers and its
    limit at infinity). A starting point with rhodot0 = 0 is itself a turning point. An invalid
    y0 raises ValueError; under the caller's jit or vmap, where it cannot, both are nan.
    """
    return _turning_points(model, checked(model, y0))


@persistent_jit
def _turning_points(model: RollingSphere, y0: Array) -> tuple[Array, Array]:
    rho_min, rho_max = turning_radii(Orbit(model, y0))
    invalid = jnp.isnan(y0[0])  # `checked`'s mark of an invalid traced state
    return jnp.where(invalid, jnp.nan, rho_min), jnp.where(invalid, jnp.nan, rho_max)


@persistent_jit
def motion_code(model: RollingSphere, y0: Array) -> Array:
    """The `Motion` code of the frictionless orbit through an already checked y0 (`classify`
    without its check, for use under vmap)."""
    orbit = Orbit(model, y0)
    rho_min, rho_max = turning_radii(orbit)
    path = RadialPath(orbit, rho_min, rho_max)
    lifts_off = jnp.isfinite(liftoff_radius(path)[0])
    falls = jnp.isnan(rho_min) & (~jnp.isinf(rho_max) | ~path.outward)
    code = jnp.where(jnp.isinf(rho_max), Motion.ESCAPES, Motion.BOUND)
    code = jnp.where(falls, Motion.FALLS, code)
    code = jnp.where(lifts_off, Motion.LIFTS_OFF, code)
    return jnp.where(jnp.isnan(y0[0]), INVALID_MOTION, code)  # `checked`'s invalid traced state


def classify(model: RollingSphere, y0: ArrayLike) -> Motion | Array:
    """The `Motion` of the frictionless orbit through y0, no integration: LIFTS_OFF where N
    reaches 0 on the way (`liftoff`), else FALLS or ESCAPES (whichever way an orbit with no
    turning point first moves) or BOUND.

    **Returns:** a `Motion` member for one concrete state; an array of codes under jit or vmap,
    where an invalid state (a ValueError when concrete) has the code -1 (`INVALID_MOTION`).
    """
    code = motion_code(model, checked(model, y0))
    concrete = concrete_values(code)
    return Motion(int(concrete)) if concrete is not None and concrete.ndim == 0 else code


def _quadratures(model: RollingSphere, y0: ArrayLike) -> dict[str, Array]:
    """The radial period, apsidal angle and lift-off of the orbit through y0 (one compilation)."""
    return _checked_quadratures(model, checked(model, y0))


@persistent_jit
def _checked_quadratures(model: RollingSphere, y0: Array) -> dict[str, Array]:
    orbit = Orbit(model, y0)
    rho_min, rho_max = turning_radii(orbit)
    bound = jnp.isfinite(rho_min) & jnp.isfinite(rho_max)
    a, c = jnp.where(bound, rho_min, y0[0]), jnp.where(bound, rho_max, y0[0])
    values = {
        name: jnp.where(bound, 2 * bound_integral(orbit, a, c, 0.0, jnp.pi, angular), jnp.nan)
        for name, angular in (("radial_period", False), ("apsidal_angle", True))
    }
    values["liftoff"] = liftoff_along(RadialPath(orbit, rho_min, rho_max))
    return values


def radial_period(model: RollingSphere, y0: ArrayLike) -> Array:
    """The time from one apocentre to the next, 2 * integral of d rho / |rhodot|; nan if not
    bound. Continuous down to a circular orbit, where it is 2 pi / kappa (the radial frequency
    of `small_oscillation_apsidal_angle`)."""
    return _quadratures(model, y0)["radial_period"]


def apsidal_angle(model: RollingSphere, y0: ArrayLike) -> Array:
    """phi swept from one apocentre to the next, 2 * integral of phidot / |rhodot| d rho.

    Signed like phidot (L_z); 2 pi for a closed Kepler ellipse, 2 pi sqrt(2/3) near-circular on a
    cone; continuous down to a circular orbit (`small_oscillation_apsidal_angle`).
    """
    return _quadratures(model, y0)["apsidal_angle"]


def liftoff(model: RollingSphere, y0: ArrayLike) -> tuple[Array, Array]:
    """(rho, t) where the frictionless orbit through y0 first leaves the surface (the physical
    normal force N of eq. 62 reaches 0), predicted without integration (`orbit_quadrature`).

    **Returns:** (nan, inf) where it never does, or falls in first; t = 0 where N < 0 at y0.
    """
    return _quadratures(model, y0)["liftoff"]


def _radial_rate(t, y, model):
    return y[1]


def measure_orbit(
    model: RollingSphere, y0: ArrayLike, *, rtol: float = 1e-12, atol: float = 1e-14
) -> dict[str, Array]:
    """The apsides, radial period and apsidal angle of the orbit through y0, by integration.

    The check on the quadratures: start at the apocentre (same E and L_z), integrate with
    `simulate` to a quarter and three quarters of the quadrature's period, and from there to the
    next sign change of rhodot (an event with root finding): the pericentre and the apocentre.

    **Returns:** a dict with rho_min, rho_max, radial_period, apsidal_angle (nan if not bound).
    """
    y0 = jnp.asarray(y0, dtype=float)
    keys = ("rho_min", "rho_max", "radial_period", "apsidal_angle")
    rho_min, rho_max = turning_points(model, y0)
    period = radial_period(model, y0)
    if not bool(jnp.isfinite(period)):
        return dict.fromkeys(keys, jnp.asarray(jnp.nan))
    if model.has_spin:
        momentum, spin = reduced_momentum_and_spin(model, y0, rho_max)
        start = start_state(model, rho_max, 0.0, momentum / rho_max**2).at[4].set(spin)
    else:
        start = start_state(
            model, rho_max, 0.0, model.angular_momentum(y0) / (model.m * rho_max**2)
        )
    quarters = simulate(
        model, start, 0.75 * period, ts=jnp.stack([0.25, 0.75]) * period, rtol=rtol, atol=atol
    )
    turns = []
    for i, t0 in enumerate((0.25 * period, 0.75 * period)):
        traj = simulate(
            model,
            quarters.ys[i],
            t0 + period,
            t0=t0,
            num_points=2,
            events=[_radial_rate],
            rtol=rtol,
            atol=atol,
        )
        ok = traj.status == Status.EVENT
        turns.append((jnp.where(ok, traj.t_end, jnp.nan), jnp.where(ok, traj.y_end, jnp.nan)))
    (_, pericentre), (t_apo, apocentre) = turns
    return dict(zip(keys, (pericentre[0], apocentre[0], t_apo, apocentre[2]), strict=True))


def _slope_and_curvature(model: RollingSphere, rho: Array) -> tuple[Array, Array]:
    """f'(rho) and f''(rho), elementwise."""
    return jnp.vectorize(model.surface.slope)(rho), jnp.vectorize(model.surface.curvature)(rho)


def circular_phidot(model: RollingSphere, rho: ArrayLike) -> Array:
    """|phidot| of the circular orbit at rho: rho phidot^2 = g f'/(1 + k); nan where f' <= 0."""
    slope = jnp.vectorize(model.surface.slope)(jnp.asarray(rho, dtype=float))
    square = model.g * slope / ((1 + model.k) * rho)
    return jnp.where(square > 0, jnp.sqrt(jnp.where(square > 0, square, 1.0)), jnp.nan)


def circular_orbit_stable(model: RollingSphere, rho: ArrayLike) -> Array:
    """Whether the circular orbit at rho is stable: V_eff'' > 0, i.e. 3 + rho f''/f' > 0 (plus
    the marble's kappa f' (f' - rho psi'), for a circular orbit without spin)."""
    rho = jnp.asarray(rho, dtype=float)
    slope, curvature = _slope_and_curvature(model, rho)
    correction = slope * circular_spin_correction(model, rho)
    return (slope > 0) & (3 * slope + rho * curvature + correction > 0)


def small_oscillation_apsidal_angle(model: RollingSphere, rho: ArrayLike) -> Array:
    """The apsidal angle of near-circular orbits at rho: 2 pi sqrt((1 + f'^2) / (3 + rho f''/f')).

    Derivation: with L_z^2 = m^2 rho^4 phidot_c^2 and rho phidot_c^2 = g f'/(1 + k),
    V_eff'' = m (1 + k) phidot_c^2 (3 + rho f''/f'), so radial oscillations have
    kappa^2 = V_eff'' / (m (1 + k)(1 + f'^2)), and the angle is 2 pi phidot_c / kappa. The marble
    (circular orbit without spin) adds kappa f' (f' - rho psi') to 3 + rho f''/f', kappa =
    k/(1 + k), tan psi = f' (docs/models.md).
    """
    rho = jnp.asarray(rho, dtype=float)
    slope, curvature = _slope_and_curvature(model, rho)
    stiffness = 3 + rho * curvature / slope + circular_spin_correction(model, rho)
    return 2 * jnp.pi * jnp.sqrt((1 + slope**2) / stiffness)


class Separatrices(NamedTuple):
    """The separatrices in |phidot0| for a start at (rho0, rhodot0), and the escape's error.

    `escape_uncertainty` is 0 where the escape barrier is a maximum of V_eff or the surface
    knows its height at infinity, and the extrapolation's error where that limit was estimated
    (`AbstractSurface.height_at_infinity`)."""

    phidot_fall: Array
    phidot_escape: Array
    escape_uncertainty: Array


def separatrices(model: RollingSphere, rho0: ArrayLike, rhodot0: ArrayLike = 0.0) -> Separatrices:
    """The separatrices for a start at (rho0, rhodot0), with the escape's uncertainty.

    With w = phidot0^2, E - V_eff(rho) = A - m g f(rho) + m (1 + k) rho0^2 w (1 - rho0^2/rho^2) / 2,
    where A is the energy at w = 0. Inside rho0 it falls with w, outside it grows, so the sphere
    falls in iff w < min over (edge, rho0) of W(rho), the w at which E = V_eff(rho) (the highest
    barrier of V_eff), and escapes iff w > sup over (rho0, inf] of W, its limit at infinity
    W(inf) = 2 (g f(inf) - A/m) / ((1 + k) rho0^2) included (for the rubber ball). The extrema of
    W are found on a geometric grid and refined by bisection on W'.

    **Returns:** phidot_fall, nan where the sphere cannot fall in with L_z != 0 (the inner edge
    is the axis, guarded by the centrifugal barrier); phidot_escape, nan where it can never
    escape (f grows without bound), 0 where any phidot0 escapes.
    """
    rho0 = jnp.asarray(rho0, dtype=float)
    rhodot0 = jnp.asarray(rhodot0, dtype=float)
    rho0 = checked(model, start_state(model, rho0, rhodot0))[0]
    return Separatrices(*_separatrices(model, rho0, rhodot0))


@persistent_jit
def _separatrices(model: RollingSphere, rho0: Array, rhodot0: Array) -> tuple[Array, ...]:
    threshold = Thresholds(model, rho0, rhodot0)
    (_, inner), (_, outer) = threshold.barriers()
    fall = jnp.where(
        model.surface.inner_edge() > 0, jnp.sqrt(jnp.maximum(threshold(inner), 0.0)), jnp.nan
    )
    far, far_error = threshold.at_infinity()
    barrier = threshold(outer)
    # a nan barrier (a marble's reduction ended) defers to the limit; an unknown limit (nan
    # heights far out) leaves the grid's barrier, with an unknown uncertainty
    at_infinity = jnp.isnan(barrier) | (far >= barrier)
    w = jnp.where(at_infinity, far, barrier)
    escape = jnp.where(jnp.isinf(w) & (w > 0), jnp.nan, jnp.sqrt(jnp.maximum(w, 0.0)))
    error = jnp.where(
        at_infinity & (w > 0), far_error / (2 * jnp.where(escape > 0, escape, 1.0)), 0.0
    )
    error = jnp.where(jnp.isnan(far), jnp.inf, error)
    return fall, escape, jnp.where(jnp.isnan(escape), jnp.nan, error)


def critical_phidot(
    model: RollingSphere, rho0: ArrayLike, rhodot0: ArrayLike = 0.0
) -> tuple[Array, Array]:
    """(phidot_fall, phidot_escape): the separatrices in |phidot0| (`separatrices`).

    Warns where the escape rests on an extrapolated height at infinity whose error reaches 1e-9
    of it (concrete values only; `separatrices` gives the uncertainty).
    """
    fall, escape, error = separatrices(model, rho0, rhodot0)
    escape_value, error_value = concrete_values(escape), concrete_values(error)
    if escape_value is not None and error_value is not None:
        if np.any(error_value > 1e-9 * np.abs(escape_value)):
            warnings.warn(
                f"the escape separatrix rests on an extrapolated height at infinity; its "
                f"uncertainty is up to {np.nanmax(error_value):.3g} rad/s (give the surface's "
                f"limit, e.g. FunctionSurface(..., at_infinity=...)).",
                stacklevel=2,
            )
    return fall, escape

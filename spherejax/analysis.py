"""Orbit analysis without integration: effective potential, turning points, periods, separatrices.

Without drag, E and L_z are conserved, and the radial motion obeys (eqs. 29-31 generalised)

    m (1 + k) (1 + f'^2) rhodot^2 / 2 = E - V_eff(rho),
    V_eff(rho) = (1 + k) L_z^2 / (2 m rho^2) + m g f(rho),

which is exact: the factor (1 + f'^2) only rescales time, so the turning points and the bound,
falling or escaping character follow from E - V_eff alone, and periods and the apsidal angle are
quadratures. Roots are bracketed on a geometric grid and refined by bisection (optimistix); the
quadratures substitute rho = rho_min + (rho_max - rho_min)(1 - cos u)/2, which removes the
inverse-square-root endpoint singularities, and use Gauss-Legendre nodes in u.

The marble (rolling="marble") exchanges L and its spin s along the meridian, linearly in
(L, s) with rho as the variable (Routh's reduction, `_routh`): with L(rho), s(rho) from it,

    V_eff(rho) = (1 + k) m L(rho)^2 / (2 rho^2) + m k s(rho)^2 / 2 + m g f(rho),

and everything above holds with phidot = L(rho) / rho^2. Its separatrices are for a start
without spin.

Precision: E - V_eff is a difference, so for nearly circular orbits it loses digits. The
quadratures agree with integration to 1e-6 and better down to a radial amplitude of about 1e-3
of rho, lose accuracy below it (4e-5 at 1e-4), and return nan where the difference can no longer
be resolved; `small_oscillation_apsidal_angle` is the answer there.
"""

import enum

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ._checks import concrete_values
from ._integrate import simulate
from ._model import RollingSphere
from ._routh import Reduction, circular_spin_correction, compiled_for_the_marble, marble_orbit
from ._status import Status
from ._types import Array, ArrayLike, Scalar, State

_GRID = 2048  # points per geometric grid
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(160)


class Motion(enum.IntEnum):
    """The fate of a frictionless orbit: BOUND, FALLS (reaches the inner edge) or ESCAPES."""

    BOUND = 0
    FALLS = 1
    ESCAPES = 2


def effective_potential(model: RollingSphere, rho: ArrayLike, Lz: ArrayLike) -> Array:
    """V_eff(rho) = (1 + k) L_z^2 / (2 m rho^2) + m g f(rho), eq. (31) for any surface.

    The rubber ball's: a marble's L_z changes with rho (Routh's reduction), so its V_eff is a
    property of the orbit (`turning_points` and the quadratures use it)."""
    if model.rolling == "marble":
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


def _start(model: RollingSphere, rho0, rhodot0, phidot0=0.0) -> Array:
    """The state (rho0, rhodot0, 0, phidot0[, 0]): the marble starts without spin."""
    parts = [rho0, rhodot0, jnp.zeros_like(rho0), phidot0 + jnp.zeros_like(rho0)]
    return jnp.stack(parts + [jnp.zeros_like(rho0)] * (len(model.state_names) - 4))


def _check(model: RollingSphere, y0: Array) -> Array:
    """y0, after checking that the model conserves energy and that y0 is a valid state."""
    if model.drag is not None or model.rolling_resistance is not None:
        raise ValueError(
            "orbit analysis needs the frictionless model (E and L_z conserved); build the "
            "RollingSphere without drag and rolling_resistance, or integrate with sj.simulate."
        )
    return eqx.error_if(
        y0,
        ~model.valid_state(y0),
        "y0 must be finite, with rho > 0 inside the surface's domain.",
    )


def _orbit(model: RollingSphere, y0: State):
    """(D, phidot): D(rho) = E - V_eff(rho), which is m (1 + k)(1 + f'^2) rhodot^2 / 2 along the
    orbit, and phidot(rho); for the marble through Routh's reduction."""
    if model.rolling == "marble":
        return marble_orbit(model, y0)
    energy, lz = model.energy(y0), model.angular_momentum(y0)
    return (
        lambda rho: energy - effective_potential(model, rho, lz),
        lambda rho: lz / (model.m * rho**2),
    )


@compiled_for_the_marble
def reduced_momentum_and_spin(model: RollingSphere, y0: ArrayLike, rho: ArrayLike) -> Array:
    """(rho^2 phidot, spin) where the marble's frictionless orbit through y0 passes rho (Routh's
    reduction; any rho between the inner edge and 1e12 rho0, reached or not)."""
    y0 = _check(model, jnp.asarray(y0, dtype=float))
    if model.rolling != "marble":
        raise ValueError("reduced_momentum_and_spin is for a RollingSphere with rolling='marble'.")
    reduction = Reduction.build(model, y0[0])
    at = lambda r: reduction.momentum_and_spin(r, y0[0] ** 2 * y0[3], y0[4])  # noqa: E731
    return jnp.vectorize(at, signature="()->(2)")(jnp.asarray(rho, dtype=float))


def _inward_grid(rho0: Scalar, edge: Scalar) -> Array:
    """Radii from just below rho0 down to just above the inner edge, decreasing."""
    span = rho0 - edge
    near_start = rho0 - span * jnp.geomspace(1e-13, 0.5, _GRID)
    near_edge = edge + span * jnp.geomspace(0.5, 1e-15, _GRID)[1:]
    return jnp.concatenate([near_start, near_edge])


def _outward_grid(rho0: Scalar) -> Array:
    """Radii from just above rho0 out to 1e12 rho0, increasing."""
    return rho0 * (1 + jnp.geomspace(1e-13, 1e12, 2 * _GRID))


def _bisect(fn, lower: Scalar, upper: Scalar) -> Scalar:
    """A root of fn in [lower, upper] by bisection (optimistix), orienting fn to rise across it.

    Where fn does not change sign, the result is an end of the interval (callers mask it).
    """
    rising = fn(lower) <= fn(upper)
    solver = optx.Bisection(rtol=0.0, atol=1e-15 * jnp.maximum(jnp.abs(upper), 1e-300), flip=False)
    sol = optx.root_find(
        lambda r, _: jnp.where(rising, fn(r), -fn(r)),
        solver,
        0.5 * (lower + upper),
        options={"lower": lower, "upper": upper},
        throw=False,
        max_steps=256,
    )
    return sol.value


def _first_root(fn, start: Scalar, grid: Array, probe: Scalar) -> tuple[Scalar, Array]:
    """The first sign change of fn (from >= 0 to < 0) along grid from start, by bisection.

    Besides the grid, fn is probed at `probe` (the top of the effective potential's barrier), so
    that a narrow dip below zero between grid points (an orbit just beyond a separatrix grazes
    the barrier) is not missed.

    **Returns:** (root, found); the root is nan where fn never turns negative.
    """
    values = jax.vmap(fn)(grid)
    negative = values < 0
    index = jnp.argmax(negative)
    distance = jnp.abs(grid - start)
    first = jnp.where(jnp.any(negative), distance[index], jnp.inf)
    probe_first = jnp.where(fn(probe) < 0, jnp.abs(probe - start), jnp.inf)
    found = jnp.isfinite(jnp.minimum(first, probe_first))
    outside = jnp.where(probe_first < first, probe, grid[index])
    before = jnp.sum(distance < jnp.abs(outside - start)) - 1  # last grid point before it
    inside = jnp.where(before >= 0, grid[jnp.maximum(before, 0)], start)
    root = _bisect(fn, jnp.minimum(inside, outside), jnp.maximum(inside, outside))
    return jnp.where(found, root, jnp.nan), found


def _threshold(model: RollingSphere, rho0: Scalar, rhodot0: Scalar):
    """W(rho): the phidot0^2 at which E = V_eff(rho) for a start at (rho0, rhodot0).

    With w = phidot0^2, E - V_eff(rho) = m (1 + k) rho0^2 (rho0^2 / rho^2 - 1) (W(rho) - w) / 2, so
    inside rho0 the sign of E - V_eff is that of W - w, and outside it the opposite. The marble
    (started without spin, so that L = Phi_LL L0 and s = Phi_sL L0) replaces rho0^2 - rho^2 by
    rho0^2 Phi_LL^2 - rho^2 + k rho0^2 rho^2 Phi_sL^2 / (1 + k).
    """
    base = model.energy(_start(model, rho0, rhodot0))
    mk = model.m * (1 + model.k)
    if model.rolling == "marble":
        reduction = Reduction.build(model, rho0)
        column = lambda rho: reduction.matrix(rho)[:, 0]  # noqa: E731
    else:
        column = lambda rho: jnp.stack([jnp.ones_like(rho), jnp.zeros_like(rho)])  # noqa: E731

    def threshold(rho):
        numerator = 2 * (base - model.m * model.g * model.surface.height(rho)) * rho**2
        momentum, spin = column(rho)
        barrier = (
            rho0**2 * momentum**2 - rho**2 + model.k * rho0**2 * rho**2 * spin**2 / (1 + model.k)
        )
        return numerator / (mk * rho0**2 * barrier)

    return threshold


def _barriers(model: RollingSphere, rho0: Scalar, rhodot0: Scalar):
    """The grids and the barrier tops (min of W inside rho0, max of W outside), and W."""
    threshold = _threshold(model, rho0, rhodot0)
    inward = _inward_grid(rho0, model.surface.inner_edge())
    outward = _outward_grid(rho0)
    inner_values = jax.vmap(threshold)(inward)
    outer_values = jax.vmap(threshold)(outward)
    # nan where a marble's reduction ends (the slope passed MAX_SLOPE): skipped
    inner = _extremum(threshold, inward, jnp.nanargmin(inner_values))
    outer = _extremum(threshold, outward, jnp.nanargmax(outer_values))
    return threshold, (inward, inner), (outward, outer, outer_values)


@compiled_for_the_marble
def turning_points(model: RollingSphere, y0: ArrayLike) -> tuple[Array, Array]:
    """(rho_min, rho_max) of the frictionless orbit through y0, from E - V_eff = 0.

    rho_min is nan where the sphere falls into the inner edge (a singular centre or the end of
    the surface's domain), rho_max is inf where it escapes. A starting point with rhodot0 = 0 is
    itself a turning point.
    """
    y0 = _check(model, jnp.asarray(y0, dtype=float))
    excess, _ = _orbit(model, y0)
    rho0 = y0[0]
    _, (inward, inner), (outward, outer, _) = _barriers(model, rho0, y0[1])
    rho_min, _ = _first_root(excess, rho0, inward, inner)
    rho_max, found = _first_root(excess, rho0, outward, outer)
    return rho_min, jnp.where(found, rho_max, jnp.inf)


def classify(model: RollingSphere, y0: ArrayLike) -> Motion | Array:
    """The `Motion` of the frictionless orbit through y0 (FALLS before ESCAPES), no integration.

    **Returns:** a `Motion` member for one concrete state; an array of codes under jit or vmap.
    """
    rho_min, rho_max = turning_points(model, y0)
    code = jnp.where(jnp.isinf(rho_max), Motion.ESCAPES, Motion.BOUND)
    code = jnp.where(jnp.isnan(rho_min), Motion.FALLS, code)
    concrete = concrete_values(code)
    return Motion(int(concrete)) if concrete is not None and concrete.ndim == 0 else code


def _quadrature(model: RollingSphere, y0: Array, angular, rho_min, rho_max) -> Array:
    """2 * integral of (phidot if angular else 1) / |rhodot(rho)| over [rho_min, rho_max]; nan
    if not bound."""
    excess, phidot = _orbit(model, y0)
    weight = phidot if angular else jnp.ones_like
    u = jnp.pi * (jnp.asarray(_NODES) + 1) / 2
    span = rho_max - rho_min
    rho = rho_min + span * (1 - jnp.cos(u)) / 2
    slope = jax.vmap(model.surface.slope)(rho)
    inertia = model.m * (1 + model.k) * (1 + slope**2)
    speed = jnp.sqrt(2 * jnp.maximum(jax.vmap(excess)(rho), 0.0) / inertia)
    integrand = jax.vmap(weight)(rho) * (span * jnp.sin(u) / 2) / speed
    value = 2 * (jnp.pi / 2) * jnp.sum(jnp.asarray(_WEIGHTS) * integrand)
    bound = jnp.isfinite(rho_min) & jnp.isfinite(rho_max) & jnp.isfinite(value)
    return jnp.where(bound, value, jnp.nan)


@compiled_for_the_marble
def radial_period(model: RollingSphere, y0: ArrayLike) -> Array:
    """The time from one apocentre to the next, 2 * integral of d rho / |rhodot|."""
    y0 = jnp.asarray(y0, dtype=float)
    return _quadrature(model, y0, False, *turning_points(model, y0))


@compiled_for_the_marble
def apsidal_angle(model: RollingSphere, y0: ArrayLike) -> Array:
    """phi swept from one apocentre to the next, 2 * integral of phidot / |rhodot| d rho.

    Signed like phidot (L_z); 2 pi for a closed Kepler ellipse, 2 pi sqrt(2/3) near-circular on a
    cone.
    """
    y0 = jnp.asarray(y0, dtype=float)
    return _quadrature(model, y0, True, *turning_points(model, y0))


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
    if model.rolling == "marble":
        momentum, spin = reduced_momentum_and_spin(model, y0, rho_max)
        start = _start(model, rho_max, 0.0, momentum / rho_max**2).at[4].set(spin)
    else:
        start = _start(model, rho_max, 0.0, model.angular_momentum(y0) / (model.m * rho_max**2))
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


def _extremum(fn, grid: Array, index: Array) -> Array:
    """Where fn' vanishes between the neighbours of grid[index] (grid[index] at the grid's ends)."""
    last = grid.shape[0] - 1
    a, b = grid[jnp.maximum(index - 1, 0)], grid[jnp.minimum(index + 1, last)]
    extremum = _bisect(jax.grad(fn), jnp.minimum(a, b), jnp.maximum(a, b))
    inside = (index > 0) & (index < last) & jnp.isfinite(fn(a)) & jnp.isfinite(fn(b))
    return jnp.where(inside, extremum, grid[index])


@compiled_for_the_marble
def critical_phidot(
    model: RollingSphere, rho0: ArrayLike, rhodot0: ArrayLike = 0.0
) -> tuple[Array, Array]:
    """(phidot_fall, phidot_escape): the separatrices in |phidot0| for a start at (rho0, rhodot0).

    With w = phidot0^2, E - V_eff(rho) = A - m g f(rho) + m (1 + k) rho0^2 w (1 - rho0^2/rho^2) / 2,
    where A is the energy at w = 0. Inside rho0 it falls with w, outside it grows, so the sphere
    falls in iff w < min over (edge, rho0) of W(rho), the w at which E = V_eff(rho) (the highest
    barrier of V_eff), and escapes iff w > sup over (rho0, inf] of W (the limit at infinity
    included). The extremum of W is found on a geometric grid and refined by bisection on W'.

    **Returns:** phidot_fall, nan where the sphere cannot fall in with L_z != 0 (the inner edge
    is the axis, guarded by the centrifugal barrier); phidot_escape, nan where it can never
    escape (f grows without bound), 0 where any phidot0 escapes.
    """
    rho0 = jnp.asarray(rho0, dtype=float)
    rhodot0 = jnp.asarray(rhodot0, dtype=float)
    _check(model, _start(model, rho0, rhodot0))
    threshold, (_, inner), (_, outer, values) = _barriers(model, rho0, rhodot0)
    fall = jnp.where(
        model.surface.inner_edge() > 0, jnp.sqrt(jnp.maximum(threshold(inner), 0.0)), jnp.nan
    )
    escape = threshold(outer)
    far = values[-1]
    converged = jnp.abs(far - values[-2]) <= 1e-6 * jnp.maximum(jnp.abs(far), 1e-300)
    bounded = (jnp.argmax(values) < values.shape[0] - 1) | converged
    escape = jnp.where(bounded, jnp.sqrt(jnp.maximum(escape, 0.0)), jnp.nan)
    return fall, escape

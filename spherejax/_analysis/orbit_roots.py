"""Roots and barriers of a frictionless orbit: turning points and the separatrices' thresholds.

Roots are bracketed on geometric grids (inwards to the surface's inner edge, outwards to 1e12
rho0) and refined by bisection (optimistix). Beyond the outward grid the orbit's limit at
infinity decides: where E is below U(inf) the outer turning point lies further out, and is found
by bisection in ln rho up to 1e300.
"""

import jax
import jax.numpy as jnp
import optimistix as optx

from .._core.types import Array, Scalar
from .orbit import Orbit, start_state
from .routh import Reduction

_GRID = 2048  # points per half grid: every grid has 2 _GRID - 1 radii
_FARTHEST = 1e300


def inward_grid(rho0: Scalar, edge: Scalar) -> Array:
    """Radii from just below rho0 down to just above the inner edge, decreasing."""
    span = rho0 - edge
    near_start = rho0 - span * jnp.geomspace(1e-13, 0.5, _GRID)
    near_edge = edge + span * jnp.geomspace(0.5, 1e-15, _GRID)[1:]
    return jnp.concatenate([near_start, near_edge])


def outward_grid(rho0: Scalar) -> Array:
    """Radii from just above rho0 out to 1e12 rho0, increasing."""
    return rho0 * (1 + jnp.geomspace(1e-13, 1e12, 2 * _GRID - 1))


def path_grid(start: Scalar, end: Scalar, edge: Scalar) -> Array:
    """Radii from start to end, clustered at both: outwards to 1e12 start where end is inf,
    inwards to the edge where end is nan (the orbit falls in)."""
    span = (1 - jnp.cos(jnp.linspace(0.0, jnp.pi, 2 * _GRID - 1))) / 2
    finite = start + (jnp.where(jnp.isfinite(end), end, start) - start) * span
    unbounded = jnp.where(jnp.isnan(end), inward_grid(start, edge), outward_grid(start))
    return jnp.where(jnp.isfinite(end), finite, unbounded)


def bisect(fn, lower: Scalar, upper: Scalar) -> Scalar:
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


def first_root(fn, start: Scalar, grid: Array, probe: Scalar) -> tuple[Scalar, Array]:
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
    probed = probe_first < first
    outside = jnp.where(probed, probe, grid[index])
    # the last grid point before it, by index (a distance recomputed under jit may round apart)
    before = jnp.where(probed, jnp.sum(distance < probe_first), index) - 1
    inside = jnp.where(before >= 0, grid[jnp.maximum(before, 0)], start)
    root = bisect(fn, jnp.minimum(inside, outside), jnp.maximum(inside, outside))
    return jnp.where(found, root, jnp.nan), found


def extremum(fn, grid: Array, index: Array) -> Array:
    """Where fn' vanishes between the neighbours of grid[index] (grid[index] at the grid's ends)."""
    last = grid.shape[0] - 1
    a, b = grid[jnp.maximum(index - 1, 0)], grid[jnp.minimum(index + 1, last)]
    top = bisect(jax.grad(fn), jnp.minimum(a, b), jnp.maximum(a, b))
    inside = (index > 0) & (index < last) & jnp.isfinite(fn(a)) & jnp.isfinite(fn(b))
    return jnp.where(inside, top, grid[index])


class Thresholds:
    """W(rho): the phidot0^2 at which E = V_eff(rho) for a start at (rho0, rhodot0), and W(inf).

    With w = phidot0^2, E - V_eff(rho) = m (1 + k) rho0^2 (rho0^2 / rho^2 - 1) (W(rho) - w) / 2, so
    inside rho0 the sign of E - V_eff is that of W - w, and outside it the opposite. The marble
    (started without spin, so that L = Phi_LL L0 and s = Phi_sL L0) replaces rho0^2 - rho^2 by
    rho0^2 Phi_LL^2 - rho^2 + k rho0^2 rho^2 Phi_sL^2 / (1 + k). Both are divided by rho^2 here,
    so that rho = inf, where the centrifugal term vanishes, is a radius like any other.
    """

    def __init__(self, model, rho0: Scalar, rhodot0: Scalar, reduction: Reduction | None = None):
        self.model, self.rho0 = model, rho0
        self.base = model.energy(start_state(model, rho0, rhodot0)) / model.m
        if reduction is None and model.has_spin:
            reduction = Reduction.build(model, rho0)
        self.reduction = reduction  # the marble's, from rho0 (an orbit's own, where given)

    def _column(self, rho):
        if self.reduction is None:
            return jnp.ones_like(rho), jnp.zeros_like(rho)
        column = self.reduction.matrix(rho)[:, 0]
        return column[0], column[1]

    def _at(self, rho, height, inverse_square):
        k, rho0 = self.model.k, self.rho0
        momentum, spin = self._column(rho)
        barrier = rho0**2 * momentum**2 * inverse_square - 1 + k * rho0**2 * spin**2 / (1 + k)
        return 2 * (self.base - self.model.g * height) / ((1 + k) * rho0**2 * barrier), barrier

    def __call__(self, rho: Scalar) -> Scalar:
        return self._at(rho, self.model.surface.height(rho), 1 / rho**2)[0]

    def at_infinity(self) -> tuple[Scalar, Scalar]:
        """(W(inf), its uncertainty from the surface's height at infinity)."""
        far, error = self.model.surface.height_at_infinity(self.rho0)
        value, barrier = self._at(jnp.inf, far, 0.0)
        k = self.model.k
        return value, 2 * self.model.g * error / ((1 + k) * self.rho0**2 * jnp.abs(barrier))

    def barriers(self):
        """((inward grid, where W is least inside rho0), (outward grid, where W is greatest
        outside)): the tops of the inner and the outer barrier."""
        inward = inward_grid(self.rho0, self.model.surface.inner_edge())
        outward = outward_grid(self.rho0)
        inner_values = jax.vmap(self)(inward)
        outer_values = jax.vmap(self)(outward)
        # nan where a marble's reduction ends (the slope passed MAX_SLOPE): skipped
        inner = extremum(self, inward, jnp.nanargmin(inner_values))
        outer = extremum(self, outward, jnp.nanargmax(outer_values))
        return (inward, inner), (outward, outer)


def turning_radii(orbit: Orbit) -> tuple[Array, Array]:
    """(rho_min, rho_max) of an orbit: nan where it falls in, inf where it escapes."""
    model, y0 = orbit.model, orbit.y0
    rho0 = y0[0]
    (inward, inner), (outward, outer) = Thresholds(model, rho0, y0[1], orbit.reduction).barriers()
    rho_min, _ = first_root(orbit.excess, rho0, inward, inner)
    rho_max, found = first_root(orbit.excess, rho0, outward, outer)
    far, _ = orbit.far_excess()
    beyond = jnp.exp(
        bisect(lambda s: orbit.excess(jnp.exp(s)), jnp.log(outward[-1]), jnp.log(_FARTHEST))
    )
    rho_max = jnp.where(found, rho_max, jnp.where(far < 0, beyond, jnp.inf))
    return rho_min, rho_max

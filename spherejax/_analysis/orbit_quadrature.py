"""Times and angles along a frictionless orbit by quadrature, without cancellation; lift-off.

Between the turning points a = rho_min and c = rho_max, E/m - U(rho) = G(rho) (rho - a)(c - rho)
with G = U[a, rho, c], the second divided difference of U (U(a) = U(c) = E/m). G is formed from
U'' through its Peano kernel, never as a difference of U's values:

    U[a, b, c] = lam J1 + (1 - lam) J2,  lam = (b - a)/(c - a),
    J1 = int_0^1 U''(a + (b - a) s) s ds,  J2 = int_0^1 U''(c - (c - b) s) s ds

(graded towards the inner edge, `_kernel_integral`),

and rho = a + (c - a)(1 - cos u)/2 turns dt = d rho / |rhodot| into sqrt(I / (2 G)) du, I the
radial inertia (1 + k)(1 + f'^2): smooth in u, with no endpoint singularity and no span. So the
radial period T = 2 int_0^pi sqrt(I / 2G) du holds its precision down to a circular orbit,
where G = U''/2 and T = 2 pi sqrt(I / U''), the small-oscillation limit.

An orbit with one turning point (or none) is integrated from it in rho = anchor + (other -
anchor)(1 - cos v), v in [0, pi/2], which absorbs the inverse square root at the anchor.

Lift-off, where and when N first reaches 0, needs no integration either. Along a frictionless
orbit rhodot^2 and phidot are functions of rho (E and the azimuthal
integrals fixed), and so is the physical normal force N = m (a.n + g n_z) (eq. 62 with the
physical N; a.n is the surface's second fundamental form on the velocity). The sphere meets the
radii in order: from rho0 in the direction it first moves, to the first turning point (or out
to infinity, or in to the edge), then across to the other turning point; after that the radii
repeat. So the first root of N along that path (`RadialPath`) is where it leaves the surface,
and the time to it is one of the quadratures above.
"""

import jax
import jax.numpy as jnp
import numpy as np

from .._core.types import Array, Scalar
from .orbit import Orbit
from .orbit_roots import first_root, path_grid

# NumPy, not JAX, constants: a jnp array made at import would be float32 when x64 is enabled
# after `import spherejax`.
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(160)
_KERNEL_NODES, _KERNEL_WEIGHTS = np.polynomial.legendre.leggauss(48)


def _gauss(fn, lower: Scalar, upper: Scalar) -> Scalar:
    """int_lower^upper fn(x) dx, Gauss-Legendre in 160 nodes (fn vectorised over them)."""
    half = (upper - lower) / 2
    return half * jnp.sum(_WEIGHTS * fn(lower + half * (_NODES + 1)))


def _kernel_integral(orbit: Orbit, p: Array, q: Array, vanishing_at_p: bool) -> Array:
    """int_p^q U''(rho) l(rho) d rho / (q - p)^2, l = rho - p or q - rho, graded towards the
    inner edge e: rho = e + (p - e) exp(t L), L = ln((q - e)/(p - e)), t in [0, 1] (Gauss), so
    that an orbit reaching close to the edge or the axis, where U'' grows like a power, is
    integrated as accurately as a near-circular one; the weights go to t and 1 - t as q -> p."""
    edge = orbit.model.surface.inner_edge()
    t = (_KERNEL_NODES + 1) / 2
    span = jnp.log1p((q - p) / (p - edge))[:, None]
    grown = jnp.expm1(t * span)
    whole = jnp.where(span == 0, 1.0, jnp.expm1(span))
    rho = edge + (p - edge)[:, None] * (1 + grown)
    if vanishing_at_p:
        share = jnp.where(span == 0, t, grown / whole)
    else:
        share = jnp.where(span == 0, 1 - t, jnp.exp(t * span) * jnp.expm1((1 - t) * span) / whole)
    stretch = jnp.where(span == 0, 1.0, span * jnp.exp(t * span) / whole)
    curvature = jax.vmap(jax.vmap(orbit.potential_curvature))(rho)
    return jnp.sum(_KERNEL_WEIGHTS / 2 * curvature * share * stretch, axis=1)


def divided_difference(orbit: Orbit, a: Scalar, c: Scalar, lam: Array) -> Array:
    """U[a, b, c] at b = a + (c - a) lam, from U'' by its Peano kernel (the module docstring)."""
    b = a + (c - a) * lam
    a, c = jnp.broadcast_to(a, b.shape), jnp.broadcast_to(c, b.shape)
    return lam * _kernel_integral(orbit, a, b, True) + (1 - lam) * _kernel_integral(
        orbit, b, c, False
    )


def bound_integral(orbit: Orbit, a, c, u1, u2, angular: bool = False) -> Scalar:
    """int (phidot if angular else 1) dt from u1 to u2 on the bound orbit between a and c."""

    def integrand(u):
        lam = (1 - jnp.cos(u)) / 2
        rho = a + (c - a) * lam
        rate = jnp.sqrt(jax.vmap(orbit.inertia)(rho) / (2 * divided_difference(orbit, a, c, lam)))
        weight = jax.vmap(orbit.momentum_and_spin)(rho)[0] / rho**2 if angular else 1.0
        return weight * rate

    return _gauss(integrand, u1, u2)


def angle_of(a: Scalar, c: Scalar, rho: Scalar) -> Scalar:
    """u with rho = a + (c - a)(1 - cos u)/2, in [0, pi]."""
    return jnp.arccos(jnp.clip(1 - 2 * (rho - a) / (c - a), -1.0, 1.0))


def open_time(orbit: Orbit, anchor: Scalar, other: Scalar) -> Scalar:
    """The time between anchor and other (no turning point between; anchor may be one)."""

    def integrand(v):
        rho = anchor + (other - anchor) * (1 - jnp.cos(v))
        rhodot = jax.vmap(orbit.state)(rho)[:, 1]
        return jnp.abs(other - anchor) * jnp.sin(v) / rhodot

    return _gauss(integrand, 0.0, jnp.pi / 2)


class RadialPath:
    """The radii of a frictionless orbit in the order it meets them, from y0."""

    def __init__(self, orbit: Orbit, rho_min: Scalar, rho_max: Scalar):
        model, y0 = orbit.model, orbit.y0
        self.orbit = orbit
        self.rho0, self.rho_min, self.rho_max = y0[0], rho_min, rho_max
        rate = jnp.where(y0[1] != 0, y0[1], model.vector_field(0.0, y0)[1])
        self.outward = rate > 0  # it moves outwards first (from rest: accelerates outwards)
        self.turn = jnp.where(self.outward, rho_max, rho_min)  # inf or nan: it never turns
        self.other = jnp.where(self.outward, rho_min, rho_max)
        self.turns = jnp.isfinite(self.turn)

    def first_zero(self, fn) -> tuple[Array, Array]:
        """(rho, on the first leg) where fn first turns negative along the path; rho nan if
        nowhere. The first leg runs from rho0 to the first turning point."""
        edge = self.orbit.model.surface.inner_edge()
        first, on_first = first_root(
            fn, self.rho0, path_grid(self.rho0, self.turn, edge), self.rho0
        )
        start = jnp.where(self.turns, self.turn, self.rho0)
        second, on_second = first_root(fn, start, path_grid(start, self.other, edge), start)
        radius = jnp.where(on_first, first, jnp.where(on_second & self.turns, second, jnp.nan))
        return radius, on_first

    def time_to(self, radius: Scalar, on_first: Array) -> Scalar:
        """The time from y0 to radius along the path (on the first leg or after the turn)."""
        orbit, rho0 = self.orbit, self.rho0
        at = jnp.where(jnp.isfinite(radius), radius, rho0)
        # bound: smooth in u between the turning points
        bound = jnp.isfinite(self.rho_min) & jnp.isfinite(self.rho_max)
        a = jnp.where(bound, self.rho_min, rho0)
        c = jnp.where(bound, self.rho_max, 2 * rho0)
        u0, u_at, u_turn = angle_of(a, c, rho0), angle_of(a, c, at), jnp.pi * self.outward

        def span(u1, u2):
            return jnp.abs(bound_integral(orbit, a, c, u1, u2))

        bound_time = jnp.where(on_first, span(u0, u_at), span(u0, u_turn) + span(u_turn, u_at))
        # otherwise anchored at the one turning point (at rho0 where it never turns)
        anchor = jnp.where(self.turns, self.turn, rho0)
        to_turn = open_time(orbit, anchor, rho0)
        from_anchor = open_time(orbit, anchor, at)
        first_leg = jnp.where(self.turns, to_turn - from_anchor, from_anchor)
        unbound_time = jnp.where(on_first, first_leg, to_turn + from_anchor)
        return jnp.where(bound, bound_time, unbound_time)


def liftoff_radius(path: RadialPath) -> tuple[Array, Array]:
    """(rho, on the first leg) where N first reaches 0 along the path; rho nan if never."""
    return path.first_zero(lambda rho: path.orbit.model.normal_force(path.orbit.state(rho)))


def liftoff_along(path: RadialPath) -> tuple[Array, Array]:
    """(rho, t) of the first lift-off along the path; (nan, inf) if never."""
    radius, on_first = liftoff_radius(path)
    at_once = on_first & (radius == path.rho0)  # N < 0 at y0 already (the root search's probe)
    time = jnp.where(at_once, 0.0, path.time_to(radius, on_first))
    return radius, jnp.where(jnp.isfinite(radius), time, jnp.inf)

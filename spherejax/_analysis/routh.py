"""Routh's reduction: a marble on a surface of revolution, its L = rho^2 phidot and spin s as
functions of rho.

With the meridian's angle psi (tan psi = f'(rho), psi' = f'' / (1 + f'^2)) and kappa = k/(1 + k),
the marble's azimuthal and spin equations are (docs/models.md, "The marble on a surface of
revolution")

    dL/dt = -kappa rho psi' s rhodot,          ds/dt = (rho psi' - f') L rhodot / rho^2:

linear in (L, s), with rho in place of time. So along any orbit (L, s)(rho) = Phi(rho) (L0, s0),
Phi the fundamental matrix from rho0, and Phi(rho)^-1 (L, s) are Routh's two linear integrals.
Phi is integrated once per start in sigma = ln(rho - inner edge) (diffrax Dopri8, dense output)
inwards to the edge and outwards to 1e12 rho0, and read anywhere from its interpolant. Each solve
ends where the slope passes MAX_SLOPE, as a simulation does (SINGULAR): beyond it Phi is nan.
"""

import functools

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp

from .._core.types import Array, Scalar
from .._models.stops import MAX_SLOPE

_RTOL, _ATOL = 1e-13, 1e-15
_MAX_STEPS = 16384
INNER_GAP, OUTER_REACH = 1e-15, 1e12
"""The reduction spans rho - edge from INNER_GAP (rho0 - edge) to OUTER_REACH rho0."""


class _Generator(eqx.Module):
    """d Phi / d tau = direction (rho - edge) A(rho) Phi for Phi acting on (L / rho0, s), with
    sigma = direction tau, so that each solve runs forward in tau (diffrax passes the reversed
    time to an event's condition in a backward solve)."""

    surface: object
    kappa: Array
    rho0: Array
    edge: Array
    direction: float

    def radius(self, tau: Scalar) -> Scalar:
        return self.edge + jnp.exp(self.direction * tau)

    def __call__(self, tau, phi, args):
        rho = self.radius(tau)
        slope, curvature = jax.jvp(self.surface.slope, (rho,), (jnp.ones_like(rho),))
        turning = rho * curvature / (1 + slope**2)  # rho psi'
        zero = jnp.zeros_like(rho)
        matrix = jnp.stack(
            [
                jnp.stack([zero, -self.kappa * turning / self.rho0]),
                jnp.stack([(turning - slope) * self.rho0 / rho**2, zero]),
            ]
        )
        return self.direction * (rho - self.edge) * matrix @ phi


def _steep(tau, phi, args, *, field, **kwargs):
    return 1.0 - (field.surface.slope(field.radius(tau)) / MAX_SLOPE) ** 2


def _dense(field: _Generator, start: Scalar, end: Scalar) -> diffrax.Solution:
    return diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Dopri8(),
        field.direction * start,
        field.direction * end,
        None,
        jnp.eye(2),
        saveat=diffrax.SaveAt(t1=True, dense=True),
        event=diffrax.Event(functools.partial(_steep, field=field)),
        stepsize_controller=diffrax.PIDController(rtol=_RTOL, atol=_ATOL),
        max_steps=_MAX_STEPS,
        throw=False,
    )


class Reduction(eqx.Module):
    """The fundamental matrix Phi(rho) of a marble's (L, s) from rho0, inward and outward."""

    inward: diffrax.Solution
    outward: diffrax.Solution
    rho0: Array
    edge: Array

    @classmethod
    def build(cls, model, rho0: Scalar) -> "Reduction":
        """Integrate Phi from rho0 towards the inner edge and out to OUTER_REACH rho0."""
        edge = jnp.asarray(model.surface.inner_edge(), dtype=float)
        rho0 = jnp.asarray(rho0, dtype=float)
        kappa = model.k / (1 + model.k)
        start = jnp.log(rho0 - edge)
        inner = jnp.log(INNER_GAP * (rho0 - edge))
        outer = jnp.log(2 * OUTER_REACH * rho0)  # past the analysis' outermost radius
        inward = _dense(_Generator(model.surface, kappa, rho0, edge, -1.0), start, inner)
        outward = _dense(_Generator(model.surface, kappa, rho0, edge, 1.0), start, outer)
        return cls(inward, outward, rho0, edge)

    def matrix(self, rho: Scalar) -> Array:
        """Phi(rho) on (L, s), L = rho^2 phidot; nan where its solve did not reach rho.

        Beyond the outward solve's end at 2 OUTER_REACH rho0 (rho = inf included), Phi keeps
        its value there where that solve ran its course (the surface has flattened: Phi's
        generator falls off like f'/rho and rho f''), for the limits at infinity.
        """
        sigma = jnp.log(jnp.maximum(rho - self.edge, 1e-300))
        inside = rho < self.rho0
        values = []
        for solution, direction in ((self.inward, -1.0), (self.outward, 1.0)):
            tau = direction * sigma
            ran = solution.result == diffrax.RESULTS.successful
            done = ran | (solution.result == diffrax.RESULTS.event_occurred)
            held = ran & (direction > 0)
            ok = done & (tau >= solution.t0) & ((tau <= solution.ts[-1]) | held)
            clipped = jnp.clip(tau, solution.t0, solution.ts[-1])
            values.append(jnp.where(ok, solution.evaluate(clipped), jnp.nan))
        scaled = jnp.where(inside, values[0], values[1])
        unscale = jnp.stack([jnp.stack([1.0, self.rho0]), jnp.stack([1 / self.rho0, 1.0])])
        return scaled * unscale

    def momentum_and_spin(self, rho: Scalar, momentum0: Scalar, spin0: Scalar) -> Array:
        """(L, s) at rho on the orbit that has (momentum0, spin0) at rho0."""
        return self.matrix(rho) @ jnp.stack([momentum0, spin0])


def circular_spin_correction(model, rho: Array) -> Array:
    """kappa f' (f' - rho psi'), the marble's addition to 3 + rho f''/f' in V_eff'' of a
    circular orbit without spin (0 for the rubber ball; docs/models.md)."""
    if not model.has_spin:
        return jnp.zeros_like(rho)
    slope = jnp.vectorize(model.surface.slope)(rho)
    curvature = jnp.vectorize(model.surface.curvature)(rho)
    kappa = model.k / (1 + model.k)
    return kappa * slope * (slope - rho * curvature / (1 + slope**2))

"""The frictionless orbit through a state, as functions of rho alone (the analysis' ingredients).

Without drag, E and the orbit's azimuthal integrals fix everything but rhodot's sign at each rho
(eqs. 29-31 generalised). Per unit mass, with L = rho^2 phidot and the marble's spin s,

    (1 + k) (1 + f'^2) rhodot^2 / 2 = E/m - U(rho),
    U(rho) = (1 + k) L^2 / (2 rho^2) + k s^2 / 2 + g f(rho),

where the rubber ball has s = 0 and L constant, and the marble's (L, s)(rho) come from Routh's
reduction (`routh`). U'' is taken with (L, s) following rho, through dL/drho = -kappa rho psi' s
and ds/drho = (rho psi' - f') L / rho^2, so the marble's U' is -(1 + k) L^2/rho^3 + g f'
- k s L f'/rho^2 (its kappa-terms cancel) and U'' one more derivative of it (docs/models.md).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._core.checks import concrete_values
from .._core.types import Array, ArrayLike, Scalar, State
from .routh import Reduction

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(48)
_NODES, _WEIGHTS = (_NODES + 1) / 2, _WEIGHTS / 2  # on [0, 1]


def start_state(model, rho0, rhodot0, phidot0=0.0) -> Array:
    """The state (rho0, rhodot0, 0, phidot0[, 0]): the marble starts without spin."""
    parts = [rho0, rhodot0, jnp.zeros_like(rho0), phidot0 + jnp.zeros_like(rho0)]
    return jnp.stack(parts + [jnp.zeros_like(rho0)] * (len(model.state_names) - 4))


@eqx.filter_jit
def _valid_state(model, y0: Array) -> Array:
    return model.valid_state(y0)


def checked(model, y0: ArrayLike) -> Array:
    """y0 as a float array, after checking that the model conserves energy and that y0 is a
    valid state.

    A concrete y0 is checked here, before any analysis compiles (a ValueError), so that the
    compiled analysis holds no host callback and JAX's persistent cache keeps it. A traced y0
    (under the caller's jit or vmap) cannot raise: an invalid one becomes a state of NaNs, so
    that every result computed from it is NaN.
    """
    if model.drag is not None or model.rolling_resistance is not None:
        raise ValueError(
            "orbit analysis needs the frictionless model (E and L_z conserved); build the "
            "RollingSphere without drag and rolling_resistance, or integrate with sj.simulate."
        )
    y0 = jnp.asarray(y0, dtype=float)
    valid = _valid_state(model, y0)
    message = "y0 must be finite, with rho > 0 inside the surface's domain."
    concrete = concrete_values(valid)
    if concrete is None:
        return jnp.where(valid, y0, jnp.nan)
    if not concrete.all():
        raise ValueError(message)
    return y0


class Orbit:
    """The frictionless orbit through y0: its specific energy and (L, s), U and U'' at any rho."""

    def __init__(self, model, y0: State):
        self.model, self.y0 = model, y0
        self.energy = model.energy(y0) / model.m
        self.marble = model.has_spin
        self.reduction = Reduction.build(model, y0[0]) if self.marble else None

    def momentum_and_spin(self, rho: Scalar) -> tuple[Scalar, Scalar]:
        """(L, s) = (rho^2 phidot, spin) where the orbit passes rho."""
        momentum0 = self.y0[0] ** 2 * self.y0[3]
        if not self.marble:
            return momentum0 + jnp.zeros_like(rho), jnp.zeros_like(rho)
        momentum, spin = self.reduction.momentum_and_spin(rho, momentum0, self.y0[4])
        return momentum, spin

    def _potential(self, rho, momentum, spin, height) -> Scalar:
        k = self.model.k
        return (1 + k) * momentum**2 / (2 * rho**2) + k * spin**2 / 2 + self.model.g * height

    def excess(self, rho: Scalar) -> Scalar:
        """E/m - U(rho) = (1 + k)(1 + f'^2) rhodot^2 / 2 along the orbit (< 0: not reached).

        Within a quarter of the way to the inner edge from rho0 (or of rho0 outwards) it is
        formed without cancellation, as the start's radial kinetic energy minus
        (rho - rho0) U[rho0, rho], the divided difference a Gauss-Legendre mean of U'; beyond,
        as E/m - U(rho). The two agree to rounding where they meet
        (tests/test_analysis.py::test_both_forms_of_the_excess_agree_where_they_meet).
        """
        rho0, rhodot0 = self.y0[0], self.y0[1]
        window = (rho0 - self.model.surface.inner_edge()) / 4
        near = jnp.abs(rho - rho0) <= window
        start = self.inertia(rho0) * rhodot0**2 / 2
        nearby = jnp.where(near, rho, rho0 + window)  # keep the far branch's nodes in range
        mean_slope = jnp.sum(
            _WEIGHTS * jax.vmap(self.potential_slope)(rho0 + (nearby - rho0) * _NODES)
        )
        momentum, spin = self.momentum_and_spin(rho)
        far = self.energy - self._potential(rho, momentum, spin, self.model.surface.height(rho))
        return jnp.where(near, start - (rho - rho0) * mean_slope, far)

    def far_excess(self) -> tuple[Scalar, Scalar]:
        """(E/m - U(inf), its uncertainty), from the surface's height at infinity."""
        far, error = self.model.surface.height_at_infinity(self.y0[0])
        _, spin = self.momentum_and_spin(jnp.inf)
        far_potential = self._potential(1.0, 0.0, spin, far)  # no centrifugal term at infinity
        return self.energy - far_potential, self.model.g * error

    def inertia(self, rho: Scalar) -> Scalar:
        """(1 + k)(1 + f'^2), the radial inertia per unit mass."""
        return (1 + self.model.k) * (1 + self.model.surface.slope(rho) ** 2)

    def state(self, rho: Scalar) -> Array:
        """The state where the orbit passes rho moving outwards (phi = 0): rhodot >= 0."""
        momentum, spin = self.momentum_and_spin(rho)
        rhodot = jnp.sqrt(2 * jnp.maximum(self.excess(rho), 0.0) / self.inertia(rho))
        parts = [rho, rhodot, jnp.zeros_like(rho), momentum / rho**2]
        return jnp.stack(parts + [spin] * self.marble)

    def _force(self, rho, momentum, spin) -> Scalar:
        """-U'(rho) at given (L, s): the marble's kappa-terms cancel (the module docstring)."""
        k, g, slope = self.model.k, self.model.g, self.model.surface.slope(rho)
        return (1 + k) * momentum**2 / rho**3 - g * slope + k * spin * momentum * slope / rho**2

    def potential_slope(self, rho: Scalar) -> Scalar:
        """U'(rho), with (L, s) following rho along the orbit."""
        return -self._force(rho, *self.momentum_and_spin(rho))

    def potential_curvature(self, rho: Scalar) -> Scalar:
        """U''(rho), with (L, s) following rho along the orbit (the module docstring)."""
        surface, k = self.model.surface, self.model.k
        momentum, spin = self.momentum_and_spin(rho)
        rates = (jnp.zeros_like(rho), jnp.zeros_like(rho))
        if self.marble:
            slope, curvature = jax.jvp(surface.slope, (rho,), (jnp.ones_like(rho),))
            turning = rho * curvature / (1 + slope**2)  # rho psi'
            rates = (-k / (1 + k) * turning * spin, (turning - slope) * momentum / rho**2)
        tangents = (jnp.ones_like(rho), *rates)
        return -jax.jvp(self._force, (rho, momentum, spin), tangents)[1]

"""Inverse design of orbits: `fit_to_orbit` (a surface, and optionally an initial state, whose
orbit is a target Kepler ellipse) and `fit_closed_orbits` (a flexible profile on which
near-circular orbits do not precess).

Parameters are chosen by path into the model ("surface.a", "k", ...); the initial state by
component names or `fit_y0=True` for all. The default optimiser is optimistix
Levenberg-Marquardt with forward-mode Jacobians (measured faster and more reliable than optax
Adam here, see `benchmarks/gradients.py`); `method="adam"` switches to optax.
"""

from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax.numpy as jnp

from .._analysis import orbits as analysis
from .._analysis.kepler import KeplerOrbit
from .._core.types import Array, ArrayLike
from .._models.abstract import AbstractModel
from .._models.polar import RollingSphere
from .._solve.kernel import SolveOptions
from .._solve.simulate import simulate
from .optimise import Parametrisation, levenberg_marquardt
from .result import (
    FitResult,
    evaluate,
    fit_result,
    masked,
    optimise_by,
    solve_keywords,
    state_names,
)
from .verdict import FTOL, XTOL, FitVerdict, check_judging


def _polar_samples(traj):
    """(rho, rhodot, phi, phidot) of the samples' contact point, for any model
    (`AbstractModel.polar_state`; the centre's for point contact)."""
    polar = traj.polar
    return polar[..., 0], polar[..., 1], polar[..., 2], polar[..., 3]


class _OrbitResiduals(eqx.Module):
    """u -> residuals of `fit_to_orbit`: a pytree, so that fits share compiled steps.

    A Kepler orbit keeps its energy (vis-viva) and its eccentricity (Laplace-Runge-Lenz)
    vector e = (h rho phidot / GM - 1) rho_hat - (h rhodot / GM) phi_hat, h = rho^2 phidot.
    """

    setup: Parametrisation
    target: KeplerOrbit
    ts: Array
    solve_options: SolveOptions | None
    adjoint: diffrax.AbstractAdjoint | None

    def __call__(self, u):
        m, start = self.setup.unpack(u)
        ts, target = self.ts, self.target
        traj = simulate(m, start, ts[-1], ts=ts, **solve_keywords(self.solve_options, self.adjoint))
        polar = _polar_samples(traj)
        reached = jnp.isfinite(polar[0])
        rho = masked(polar[0], reached, 1.0)
        rhodot, phi = masked(polar[1], reached, 0.0), masked(polar[2], reached, 0.0)
        phidot = masked(polar[3], reached, 0.0)
        a, e, gm = target.semi_major_axis, target.eccentricity, target.GM
        vis_viva = (rhodot**2 + rho**2 * phidot**2 - gm * (2 / rho - 1 / a)) * a / gm
        h = rho**2 * phidot
        radial, tangential = h * rho * phidot / gm - 1, -h * rhodot / gm
        ex = radial * jnp.cos(phi) - tangential * jnp.sin(phi)
        ey = radial * jnp.sin(phi) + tangential * jnp.cos(phi)
        if target.periapsis_angle is None:  # orientation free: e fixed, no precession
            mean_x, mean_y = jnp.mean(ex), jnp.mean(ey)
            size = jnp.sqrt(mean_x**2 + mean_y**2) - e
            parts = [vis_viva, ex - mean_x, ey - mean_y, jnp.broadcast_to(size, ex.shape)]
        else:
            omega = target.periapsis_angle
            parts = [vis_viva, ex - e * jnp.cos(omega), ey - e * jnp.sin(omega)]
        scale = 1.0 / jnp.sqrt(ts.size)
        return scale * jnp.concatenate([jnp.where(reached, p, 1.0) for p in parts])


def _orbit_residuals(
    setup: Parametrisation, target: KeplerOrbit, revolutions, num_points, solve_options=None
):
    """residuals(adjoint) -> (u -> residual vector) for `fit_to_orbit`."""
    ts = jnp.linspace(0.0, revolutions * target.period, num_points)
    return lambda adjoint: _OrbitResiduals(setup, target, ts, solve_options, adjoint)


def fit_to_orbit(
    model: AbstractModel,
    y0: ArrayLike,
    target: KeplerOrbit,
    *,
    params: Sequence[str] = ("surface.a", "surface.n"),
    fit_y0: bool | Sequence[str] = False,
    steps: int = 100,
    revolutions: float = 2.0,
    num_points: int = 200,
    method: str = "lm",
    loss_tol: float = 1e-6,
    rtol: float = 1e-8,
    atol: float = 1e-12,
    learning_rate: float = 0.02,
    gradient: str = "reverse",
    progress: bool = True,
    solve_options: SolveOptions | None = None,
    ftol: float = FTOL,
    xtol: float = XTOL,
) -> FitResult:
    """Fit surface parameters (and optionally y0) so that the orbit is the target ellipse.

    The residuals, sampled over `revolutions` target periods, are the vis-viva relation
    v^2 - GM (2/rho - 1/a) over GM/a (size, and so the period) and the eccentricity vector
    (Laplace-Runge-Lenz over GM) against the target's: against e (cos omega, sin omega) when
    the target gives `periapsis_angle`; otherwise its drift from its mean (precession) and
    the mean's length against e. Samples a solve does not reach (a fall, an escape) count 1
    each. The loss is half the mean squared residual.

    **Arguments:** `model` (a `RollingSphere`, or a `RollingBall` whose contact point's polar
    coordinates are compared), `y0` (start: e.g. `target.periapsis_state()` for the paper's
    model); `target`, a
    `kepler.KeplerOrbit`; `params`, paths to fit; `fit_y0`; `steps`, the most optimiser steps;
    `method` "lm" or "adam"; `loss_tol`, the loss below which the target counts as reached;
    `rtol`, `atol`, the optimiser's tolerances; `learning_rate`, `gradient` for Adam;
    `solve_options`, the ODE tolerances and step budget of every solve (`sj.SolveOptions`;
    default rtol 1e-11, atol 1e-13; the optimiser chooses the adjoint); `ftol`, `xtol`, the
    relative changes of the loss and of every parameter over the last 10 steps below which a
    fit whose step budget ran out counts as converged (stationary; docs/inverse-design.md).

    **Returns:** a `FitResult`; `converged` is False, with the reason, when the optimiser did
    not converge or the loss stayed above `loss_tol`.
    """
    if not isinstance(target, KeplerOrbit):
        raise ValueError(f"target must be a kepler.KeplerOrbit, got {type(target).__name__}.")
    check_judging(None, ftol, xtol)
    setup = Parametrisation.build(model, y0, params, state_names(model, fit_y0))
    residuals = _orbit_residuals(setup, target, revolutions, num_points, solve_options)
    outcome = optimise_by(
        setup, residuals, method=method, steps=steps, rtol=rtol, atol=atol,
        learning_rate=learning_rate, progress=progress, gradient=gradient,
    )  # fmt: skip
    judging = dict(ftol=ftol, xtol=xtol)
    result = fit_result(setup, outcome, evaluate(residuals(None), outcome.u), judging)
    if result.converged and result.loss > loss_tol:
        result.converged, result.verdict = False, FitVerdict.TARGET_NOT_REACHED
        result.message = (
            f"the optimiser stopped at loss {result.loss:.3g} > loss_tol {loss_tol:g}: the "
            f"target is not reached by fitting {', '.join(params)} from this start"
        )
    return result


class _PrecessionResiduals(eqx.Module):
    """u -> apsidal angle / 2 pi - 1 at the radii, for `fit_closed_orbits`."""

    setup: Parametrisation
    radii: Array

    def __call__(self, u):
        m, _ = self.setup.unpack(u)
        angle = analysis.small_oscillation_apsidal_angle(m, self.radii)
        return (angle / (2 * jnp.pi) - 1) / jnp.sqrt(self.radii.size)


def _precession_residuals(setup: Parametrisation, rho_range, num_radii: int):
    """residuals(adjoint) -> (u -> residual vector) for `fit_closed_orbits` (no solve: the
    adjoint is unused)."""
    radii = jnp.linspace(*rho_range, num_radii)
    return lambda adjoint: _PrecessionResiduals(setup, radii)


def fit_closed_orbits(
    model: RollingSphere,
    rho_range: tuple[float, float],
    *,
    params: Sequence[str],
    num_radii: int = 32,
    steps: int = 100,
    rtol: float = 1e-12,
    atol: float = 1e-14,
    progress: bool = True,
) -> FitResult:
    """Fit a flexible surface on which near-circular orbits over `rho_range` do not precess.

    The residuals are the small-oscillation apsidal angle over 2 pi, minus 1, at `num_radii`
    radii (`analysis.small_oscillation_apsidal_angle`). Its exact zero set is the family
    f'(rho) = sqrt(2 / (1 + (rho/R)^4)) (derivation in docs/inverse-design.md). Keep a scale
    parameter fixed: a flat surface (f' -> 0) is Keplerian too.
    """
    setup = Parametrisation.build(model, jnp.asarray([rho_range[0], 0.0, 0.0, 1.0]), params, ())
    residuals = _precession_residuals(setup, rho_range, num_radii)
    outcome = levenberg_marquardt(
        residuals(None), setup.initial(), steps=steps, rtol=rtol, atol=atol, progress=progress
    )
    return fit_result(setup, outcome, evaluate(residuals(None), outcome.u))

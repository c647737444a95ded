"""System identification: `fit_trajectory` fits a surface, drag and initial state to observed
positions, with standard errors from the Gauss-Newton covariance and a report of degenerate
selections. `compare_fits` (`comparison`) tells which of several models fits one data set.
"""

from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._caching.trace_cache import persistent_jit
from .._core.types import Array, ArrayLike
from .._models.abstract import AbstractModel
from .._models.params import with_parameters
from .._solve.kernel import SolveOptions
from .._solve.simulate import simulate
from .optimise import Parametrisation
from .result import (
    DEGENERACY_CONDITION,
    FitResult,
    fit_result,
    masked,
    optimise_by,
    solve_keywords,
    state_names,
)
from .verdict import FTOL, XTOL, check_judging


def _flatten(values: dict):
    """Names ("drag.coeffs[0]", ...) and one flat vector, in the user's order."""
    names = []
    for key, value in values.items():
        size = int(np.size(value))
        names.extend([key] if np.ndim(value) == 0 else [f"{key}[{i}]" for i in range(size)])
    return names, jnp.concatenate([jnp.ravel(v) for v in values.values()])


def _covariance(jacobian: np.ndarray, residual: np.ndarray, names: list[str]):
    """Gauss-Newton covariance sigma^2 (J^T J)^-1, or the names spanning a singular direction."""
    m, p = jacobian.shape
    noise = float(np.sqrt(residual @ residual / max(m - p, 1)))
    norms = np.linalg.norm(jacobian, axis=0)
    if np.any(norms == 0):
        return None, noise, tuple(n for n, v in zip(names, norms, strict=True) if v == 0)
    scaled = jacobian / norms
    eigenvalues, vectors = np.linalg.eigh(scaled.T @ scaled)
    if eigenvalues[-1] > DEGENERACY_CONDITION * max(eigenvalues[0], 0.0):
        null = np.abs(vectors[:, 0])
        return None, noise, tuple(n for n, v in zip(names, null, strict=True) if v > 0.1)
    inverse = vectors @ np.diag(1 / eigenvalues) @ vectors.T
    return noise**2 * inverse / np.outer(norms, norms), noise, ()


class _Positions(eqx.Module):
    """(model, y0, adjoint) -> simulated minus observed positions, flattened."""

    t_obs: Array
    observed: Array
    solve_options: SolveOptions | None

    def __call__(self, m, start, adjoint):
        return self.solve(m, start, adjoint)[0]

    def solve(self, m, start, adjoint):
        """The residuals and the solve's status."""
        t_obs, observed = self.t_obs, self.observed
        traj = simulate(
            m, start, t_obs[-1], ts=t_obs, **solve_keywords(self.solve_options, adjoint)
        )
        xyz = jnp.stack([traj.x, traj.y, traj.z], axis=-1)[:, : observed.shape[1]]
        reached = jnp.isfinite(xyz)
        penalty = jnp.max(jnp.abs(observed))
        residuals = jnp.where(reached, masked(xyz, reached, 0.0) - observed, penalty).ravel()
        return residuals, traj.status


def _position_residuals(t_obs, observed, solve_options=None) -> _Positions:
    return _Positions(
        jnp.asarray(t_obs, dtype=float), jnp.asarray(observed, dtype=float), solve_options
    )


class _PositionResiduals(eqx.Module):
    """u -> the position residuals of `fit_trajectory`."""

    setup: Parametrisation
    positions: _Positions
    adjoint: diffrax.AbstractAdjoint | None

    def __call__(self, u):
        return self.positions(*self.setup.unpack(u), self.adjoint)


class _PhysicalResiduals(eqx.Module):
    """The position residuals as a function of the fitted values in the user's own parameters
    (flattened: `layout` holds each name's shape), for the covariance's Jacobian."""

    setup: Parametrisation
    positions: _Positions
    fitted_model: AbstractModel
    fitted_y0: Array
    layout: tuple[tuple[str, tuple[int, ...]], ...] = eqx.field(static=True)

    def __call__(self, vector):
        sizes = [int(np.prod(shape)) for _, shape in self.layout]
        parts = jnp.split(vector, np.cumsum(sizes)[:-1])
        values = {k: p.reshape(shape) for (k, shape), p in zip(self.layout, parts, strict=True)}
        m = with_parameters(self.fitted_model, {p: values[p] for p in self.setup.paths})
        start = self.fitted_y0
        for name in self.setup.state_names:
            start = start.at[self.setup.model.state_names.index(name)].set(values[name])
        r, status = self.positions.solve(m, start, diffrax.ForwardMode())
        return r, (r, status)  # the Jacobian and, as aux, the residuals and status in one pass


@persistent_jit
def _jacobian_and_residuals(residuals: _PhysicalResiduals, vector):
    return jax.jacfwd(residuals, has_aux=True)(vector)


def fit_trajectory(
    model: AbstractModel,
    y0: ArrayLike,
    t_obs: ArrayLike,
    xy_obs: ArrayLike,
    *,
    params: Sequence[str] = ("surface.a",),
    fit_y0: bool | Sequence[str] = True,
    steps: int = 100,
    method: str = "lm",
    rtol: float = 1e-8,
    atol: float = 1e-12,
    learning_rate: float = 0.02,
    gradient: str = "reverse",
    progress: bool = True,
    solve_options: SolveOptions | None = None,
    sigma: float | None = None,
    ftol: float = FTOL,
    xtol: float = XTOL,
) -> FitResult:
    """Identify surface, drag and initial state from observed positions (x, y[, z]) at t_obs.

    Least squares on the position residuals; the standard errors come from the Gauss-Newton
    covariance sigma^2 (J^T J)^-1 at the optimum, with J the Jacobian in the user's own
    parameters and sigma^2 the residual variance. Only g/(1 + k) and c_j/(m (1 + k)) enter the
    dynamics, so a selection such as ("g", "k") has a singular covariance: it is reported in
    `degenerate` and the message, with NaN standard errors, instead of meaningless numbers.

    **Arguments:** `model` (any `AbstractModel`: observed positions are the centre's), `y0`
    (the starting guess); `t_obs` (T,) from t0 = 0; `xy_obs` (T, 2) or (T, 3); `params` (paths
    such as "surface.a", "surface.params", "surface.z"); `fit_y0` (True: every component);
    `steps`; `method`; `solve_options`, `ftol`, `xtol` as for `fit_to_orbit`; `sigma`, the
    observations' noise (standard deviation) if known, for the reduced chi^2 in the message.

    **Returns:** a `FitResult` with `stderr`, `covariance`, `noise` and `degenerate`; its
    verdict is SOLVE_FAILED, with the status, when the solve at the fitted parameters fails.
    """
    t_obs = jnp.asarray(t_obs, dtype=float)
    observed = jnp.asarray(xy_obs, dtype=float)
    if t_obs.ndim != 1 or observed.shape not in ((t_obs.size, 2), (t_obs.size, 3)):
        raise ValueError(
            f"xy_obs must have shape (T, 2) or (T, 3) for T = {t_obs.size} times, got "
            f"{observed.shape}."
        )
    times = np.asarray(t_obs)
    ordered = times.size > 0 and np.all(np.isfinite(times)) and np.all(np.diff(times) >= 0)
    if not (ordered and times[0] >= 0):
        raise ValueError("t_obs must be finite, non-decreasing times from t0 = 0 (at least one).")
    check_judging(sigma, ftol, xtol)
    setup = Parametrisation.build(model, y0, params, state_names(model, fit_y0))
    positions = _position_residuals(t_obs, observed, solve_options)
    outcome = optimise_by(
        setup, lambda adjoint: _PositionResiduals(setup, positions, adjoint), method=method,
        steps=steps, rtol=rtol, atol=atol, learning_rate=learning_rate, progress=progress,
        gradient=gradient,
    )  # fmt: skip
    values = setup.physical(outcome.u)
    names, flat = _flatten(values)
    fitted_model, fitted_y0 = setup.unpack(outcome.u)
    layout = tuple((k, tuple(np.shape(v))) for k, v in values.items())
    physical = _PhysicalResiduals(setup, positions, fitted_model, fitted_y0, layout)
    jacobian, (final, status) = _jacobian_and_residuals(physical, flat)
    covariance, noise, degenerate = _covariance(np.asarray(jacobian), np.asarray(final), names)
    errors = np.full(len(names), np.nan) if covariance is None else np.sqrt(np.diag(covariance))
    stderr = dict(zip(names, errors, strict=True))
    judging = dict(sigma=sigma, status=int(status), ftol=ftol, xtol=xtol)
    result = fit_result(
        setup, outcome, final, judging, stderr=stderr, covariance=covariance, noise=noise,
        estimates=dict(zip(names, np.asarray(flat).tolist(), strict=True)),
        fitted_positions=np.asarray(observed) + np.asarray(final).reshape(observed.shape),
        num_residuals=int(final.size), degenerate=degenerate,
    )  # fmt: skip
    if degenerate:
        result.message += (
            f"; degenerate selection: {', '.join(degenerate)} enter the trajectory only in "
            "combination (or not at all), so their standard errors are undefined; fix all but "
            "one of them"
        )
    return result

"""Inverse design and system identification through the differentiable simulator.

- `fit_to_orbit`: surface (and initial state) whose orbit is a target Kepler ellipse.
- `fit_trajectory`: surface, drag and initial state from observed positions, with standard
  errors from the Gauss-Newton covariance and a report of degenerate selections.
- `fit_closed_orbits`: a flexible profile on which near-circular orbits do not precess.
- `compare_fits`: which of several models (the rubber ball or the marble) fits one data set,
  by AIC and BIC, with each fit's parameters and standard errors.

Parameters are chosen by path into the model ("surface.a", "k", "drag.coeffs", ...); the
initial state by component names ("rho", "rhodot", "phi", "phidot") or `fit_y0=True` for all.
The default optimiser is optimistix Levenberg-Marquardt with forward-mode Jacobians (measured
faster and more reliable than optax Adam here, see `benchmarks/gradients.py`); `method="adam"`
switches to optax.
"""

import dataclasses
from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._analysis import orbits as analysis
from .._analysis.kepler import KeplerOrbit
from .._caching.trace_cache import persistent_jit
from .._core.types import Array, ArrayLike
from .._models.abstract import AbstractModel
from .._models.params import with_parameters
from .._models.polar import RollingSphere
from .._solve.kernel import SolveOptions
from .._solve.simulate import simulate
from .comparison import ModelComparison, compare_fits  # noqa: F401 (public here)
from .optimise import Parametrisation, adam, levenberg_marquardt
from .verdict import FTOL, XTOL, FitVerdict, assess, check_judging

DEGENERACY_CONDITION = 1e10
"""Condition number of the column-scaled Gauss-Newton matrix beyond which a selection is
reported as degenerate (the parameters it names enter the dynamics only in combination)."""


@dataclasses.dataclass
class FitResult:
    """The outcome of a fit.

    **Fields:** `model` and `y0` (fitted); `values` ({path or state name: fitted value});
    `loss` (final); `history` (loss per step); `steps`; `converged`; `message` (why the fit
    ended, the final loss, sigma-hat, the reduced chi^2 where `sigma` was given, and the largest
    relative parameter change over the last steps); `verdict` (that reason, a `FitVerdict`); for
    `fit_trajectory` also `stderr` ({name: standard error}, NaN where degenerate),
    `estimates` ({name: fitted number}, named like `stderr`: "drag.coeffs[0]", ...),
    `fitted_positions` (the fitted model's positions at the observed times, like `xy_obs`),
    `covariance`, `noise` (the residual standard deviation), `num_residuals` and `degenerate`
    (names involved in a singular direction, empty when the covariance is regular).
    """

    model: AbstractModel
    y0: np.ndarray
    values: dict
    loss: float
    history: list
    steps: int
    converged: bool
    message: str
    stderr: dict | None = None
    estimates: dict | None = None
    fitted_positions: np.ndarray | None = None
    covariance: np.ndarray | None = None
    noise: float | None = None
    num_residuals: int | None = None
    degenerate: tuple[str, ...] = ()
    verdict: FitVerdict | None = None


def _state_names(model, fit_y0) -> tuple[str, ...]:
    if fit_y0 is True:
        return model.state_names
    if fit_y0 is False or fit_y0 is None:
        return ()
    return tuple(fit_y0)


def _masked(samples, reached, penalty):
    """Samples where reached, else `penalty`, with NaN kept out of every gradient."""
    return jnp.where(reached, jnp.where(reached, samples, 0.0), penalty)


def _optimise(setup, residuals, *, method, steps, rtol, atol, learning_rate, progress, gradient):
    u0 = setup.initial()
    if method == "lm":
        return levenberg_marquardt(
            residuals(diffrax.ForwardMode()), u0, steps=steps, rtol=rtol, atol=atol,
            progress=progress,
        )  # fmt: skip
    if method == "adam":
        adjoint = diffrax.ForwardMode() if gradient == "forward" else None
        r = residuals(adjoint)
        loss = lambda u: 0.5 * jnp.sum(r(u) ** 2)  # noqa: E731
        return adam(
            loss, u0, steps=steps, learning_rate=learning_rate, rtol=rtol, progress=progress,
            gradient=gradient,
        )  # fmt: skip
    raise ValueError(f"method must be 'lm' or 'adam', got {method!r}.")


def _result(setup, outcome, final_residuals, judging=None, **extra) -> FitResult:
    """The FitResult; `judging` holds `verdict.assess`'s sigma, status, ftol and xtol."""
    model, y0 = setup.unpack(outcome.u)
    loss = float(0.5 * jnp.sum(jnp.asarray(final_residuals) ** 2))
    values = {k: np.asarray(v) for k, v in setup.physical(outcome.u).items()}
    size = int(np.size(final_residuals))
    verdict, message = assess(setup, outcome, loss=loss, num_residuals=size, **(judging or {}))
    return FitResult(
        model=model, y0=np.asarray(y0), values=values, loss=loss, history=outcome.history,
        steps=outcome.steps, converged=verdict.converged, message=message, verdict=verdict,
        **extra,
    )  # fmt: skip


FIT_TOLERANCES = {"rtol": 1e-11, "atol": 1e-13}
"""The default ODE tolerances of a fit's solves (tighter than simulate's, for clean Jacobians)."""


def _solve(options: SolveOptions | None, adjoint) -> dict:
    """simulate's keywords for `options` (default FIT_TOLERANCES) with the optimiser's adjoint."""
    options = SolveOptions(**FIT_TOLERANCES) if options is None else options
    if not isinstance(options, SolveOptions):
        raise ValueError(f"solve_options must be an sj.SolveOptions, got {type(options).__name__}.")
    return dict(rtol=options.rtol, atol=options.atol, max_steps=options.max_steps, adjoint=adjoint)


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
        traj = simulate(m, start, ts[-1], ts=ts, **_solve(self.solve_options, self.adjoint))
        polar = _polar_samples(traj)
        reached = jnp.isfinite(polar[0])
        rho = _masked(polar[0], reached, 1.0)
        rhodot, phi = _masked(polar[1], reached, 0.0), _masked(polar[2], reached, 0.0)
        phidot = _masked(polar[3], reached, 0.0)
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
    setup = Parametrisation.build(model, y0, params, _state_names(model, fit_y0))
    residuals = _orbit_residuals(setup, target, revolutions, num_points, solve_options)
    outcome = _optimise(
        setup, residuals, method=method, steps=steps, rtol=rtol, atol=atol,
        learning_rate=learning_rate, progress=progress, gradient=gradient,
    )  # fmt: skip
    judging = dict(ftol=ftol, xtol=xtol)
    result = _result(setup, outcome, _evaluate(residuals(None), outcome.u), judging)
    if result.converged and result.loss > loss_tol:
        result.converged, result.verdict = False, FitVerdict.TARGET_NOT_REACHED
        result.message = (
            f"the optimiser stopped at loss {result.loss:.3g} > loss_tol {loss_tol:g}: the "
            f"target is not reached by fitting {', '.join(params)} from this start"
        )
    return result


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
        traj = simulate(m, start, t_obs[-1], ts=t_obs, **_solve(self.solve_options, adjoint))
        xyz = jnp.stack([traj.x, traj.y, traj.z], axis=-1)[:, : observed.shape[1]]
        reached = jnp.isfinite(xyz)
        penalty = jnp.max(jnp.abs(observed))
        residuals = jnp.where(reached, _masked(xyz, reached, 0.0) - observed, penalty).ravel()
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


@persistent_jit
def _evaluate(residuals, u):
    return residuals(u)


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
    setup = Parametrisation.build(model, y0, params, _state_names(model, fit_y0))
    positions = _position_residuals(t_obs, observed, solve_options)
    outcome = _optimise(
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
    result = _result(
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
    return _result(setup, outcome, _evaluate(residuals(None), outcome.u))

"""What every fit shares: FitResult, the optimiser's dispatch, the solve's keywords, and how a
fit's outcome becomes a FitResult with its verdict."""

import dataclasses

import diffrax
import jax.numpy as jnp
import numpy as np

from .._caching.trace_cache import persistent_jit
from .._models.abstract import AbstractModel
from .._solve.kernel import SolveOptions
from .optimise import adam, levenberg_marquardt
from .verdict import FitVerdict, assess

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


def state_names(model, fit_y0) -> tuple[str, ...]:
    if fit_y0 is True:
        return model.state_names
    if fit_y0 is False or fit_y0 is None:
        return ()
    return tuple(fit_y0)


def masked(samples, reached, penalty):
    """Samples where reached, else `penalty`, with NaN kept out of every gradient."""
    return jnp.where(reached, jnp.where(reached, samples, 0.0), penalty)


def optimise_by(setup, residuals, *, method, steps, rtol, atol, learning_rate, progress, gradient):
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


def fit_result(setup, outcome, final_residuals, judging=None, **extra) -> FitResult:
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


def solve_keywords(options: SolveOptions | None, adjoint) -> dict:
    """simulate's keywords for `options` (default FIT_TOLERANCES) with the optimiser's adjoint."""
    options = SolveOptions(**FIT_TOLERANCES) if options is None else options
    if not isinstance(options, SolveOptions):
        raise ValueError(f"solve_options must be an sj.SolveOptions, got {type(options).__name__}.")
    return dict(rtol=options.rtol, atol=options.atol, max_steps=options.max_steps, adjoint=adjoint)


@persistent_jit
def evaluate(residuals, u):
    return residuals(u)

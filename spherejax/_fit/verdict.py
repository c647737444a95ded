"""How a fit ended: a named reason (`FitVerdict`) and the sentence that reports it.

A fit has converged when its loss and its parameters are stationary (over the last `WINDOW`
steps the loss changed by less than `ftol`, relatively, and every parameter by less than `xtol`,
relative to its magnitude or its scale), or when the optimiser's own step (or gradient) test
passed. A flat loss with parameters still moving has stalled; a step budget spent while the loss
still falls is reported with how much it fell over the last steps; a failed solve at the fitted
parameters is reported with its status.
"""

import dataclasses
import enum

import numpy as np

from .._core.status import Status

WINDOW = 10
"""Steps over which stationarity is judged."""
FTOL = 1e-6
"""Default relative loss change below which the loss counts as flat."""
XTOL = 1e-4
"""Default relative parameter change below which a parameter counts as settled."""


class FitVerdict(enum.IntEnum):
    """Why a fit ended. Fixed values, never renumbered (they are saved with a fit)."""

    STATIONARY = 0  # converged: loss and parameters flat over the last WINDOW steps
    SMALL_STEP = 1  # converged: the optimiser's step or gradient fell below its tolerance
    STALLED = 2  # the loss is flat but a parameter still moves
    BUDGET = 3  # the step budget ran out while the loss was still falling
    SOLVE_FAILED = 4  # a solve at the fitted parameters ended with a failure status
    OPTIMISER_FAILED = 5  # a non-finite step, or the optimiser gave up
    TARGET_NOT_REACHED = 6  # the optimiser stopped, but above the loss the target asks for

    @property
    def converged(self) -> bool:
        return self in (FitVerdict.STATIONARY, FitVerdict.SMALL_STEP)


@dataclasses.dataclass(frozen=True)
class Window:
    """The last steps of a fit: relative loss fall, and the largest relative parameter change
    (and whose) between any of those steps and the last."""

    steps: int
    loss_change: float
    loss_fall: float
    param_change: float
    param_name: str | None


def window(losses, params, names, scales, size: int = WINDOW) -> Window:
    """The last `size` steps of a fit's history.

    **Arguments:** `losses` (one a step); `params` (steps, P) the fitted values after each
    step, named by `names`; `scales` (P,) each value's own scale (its starting magnitude).

    **Returns:** a `Window` over min(size, steps - 1) steps (0 steps: no change known, NaN).
    """
    losses = np.asarray(losses, dtype=float)
    n = min(size, len(losses) - 1)
    if n < 1:
        return Window(0, np.nan, np.nan, np.nan, None)
    params = np.asarray(params, dtype=float).reshape(len(losses), -1)
    before, last = losses[-1 - n], losses[-1]
    denominator = max(abs(before), np.finfo(float).tiny)
    recent, final = params[-1 - n :], params[-1]
    if final.size == 0:
        change, name = 0.0, None
    else:
        size_of = np.maximum(np.abs(final), np.asarray(scales, dtype=float))
        relative = np.max(np.abs(recent - final) / size_of, axis=0)
        change, name = float(np.max(relative)), names[int(np.argmax(relative))]
    return Window(n, abs(last - before) / denominator, (before - last) / denominator, change, name)


def judge(stopped: str, recent: Window, *, ftol: float, xtol: float) -> FitVerdict:
    """The verdict on a fit the optimiser ended as `stopped`: "small_step" (its own test
    passed), "flat" (its loss stopped improving), "budget" or "failed"."""
    if stopped == "failed":
        return FitVerdict.OPTIMISER_FAILED
    if stopped == "small_step":
        return FitVerdict.SMALL_STEP
    if recent.steps >= WINDOW and recent.loss_change < ftol:
        return FitVerdict.STATIONARY if recent.param_change < xtol else FitVerdict.STALLED
    if stopped == "flat":
        return FitVerdict.STALLED
    return FitVerdict.BUDGET


def describe(verdict: FitVerdict, recent: Window, *, steps: int, ftol: float, xtol: float):
    """The sentence that says why a fit ended (without its statistics)."""
    n = recent.steps
    if verdict is FitVerdict.STATIONARY:
        return (
            f"converged after {steps} steps: over the last {n} the loss changed by "
            f"{recent.loss_change:.1e} (< ftol {ftol:g}) and every parameter by less than xtol "
            f"{xtol:g}"
        )
    if verdict is FitVerdict.SMALL_STEP:
        return f"converged after {steps} steps: the optimiser's step fell below its tolerance"
    if verdict is FitVerdict.STALLED:
        return (
            f"stalled after {steps} steps: the loss is flat (relative change "
            f"{recent.loss_change:.1e} over the last {n}) but {recent.param_name} still moves by "
            f"{recent.param_change:.1e} (relative, > xtol {xtol:g}); the fit does not pin it down"
        )
    if verdict is FitVerdict.BUDGET:
        if n == 0:
            return f"no convergence within {steps} steps"
        return (
            f"no convergence within {steps} steps: the loss was still falling, by "
            f"{recent.loss_fall:.1e} (relative) over the last {n}; allow more steps"
        )
    raise ValueError(f"describe: {verdict.name} is described by the code that finds it.")


def statistics(loss: float, num_residuals: int, num_params: int, recent: Window, sigma=None):
    """ "final loss ..., sigma-hat ..., [reduced chi^2 ...,] largest relative parameter change".

    sigma-hat = sqrt(RSS / (n - p)) with RSS = 2 loss; the reduced chi^2 = RSS / ((n - p)
    sigma^2) where the noise `sigma` is given.
    """
    rss, dof = 2.0 * loss, max(num_residuals - num_params, 1)
    parts = [f"final loss {loss:.4g}", f"sigma-hat {np.sqrt(rss / dof):.3g}"]
    if sigma is not None:
        parts.append(f"reduced chi^2 {reduced_chi2(loss, num_residuals, num_params, sigma):.3g}")
    if recent.steps > 0 and recent.param_name is not None:
        parts.append(
            f"largest relative parameter change over the last {recent.steps} steps "
            f"{recent.param_change:.2g} ({recent.param_name})"
        )
    return ", ".join(parts)


def reduced_chi2(loss: float, num_residuals: int, num_params: int, sigma: float) -> float:
    """RSS / ((n - p) sigma^2), RSS = 2 loss (the loss is half the sum of squared residuals)."""
    return 2.0 * loss / (max(num_residuals - num_params, 1) * float(sigma) ** 2)


def _trail_values(setup, trail: dict, n: int) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Names, the fitted values after each of the last n + 1 steps (rows), and their scales."""
    total = len(next(iter(trail.values()))) if trail else 0
    rows, names, scales = [], [], []
    for i in range(max(total - n - 1, 0), total):
        values = setup.physical({key: value[i] for key, value in trail.items()})
        rows.append(np.concatenate([np.ravel(np.asarray(v)) for v in values.values()]))
        if not names:
            for key, value in values.items():
                size = int(np.size(value))
                names.extend([key] if np.ndim(value) == 0 else [f"{key}[{j}]" for j in range(size)])
                scales.append(np.broadcast_to(np.asarray(setup.scales[key]), np.shape(value)))
    scales = np.concatenate([np.ravel(s) for s in scales]) if scales else np.zeros(0)
    return names, np.asarray(rows, dtype=float).reshape(len(rows), len(names)), scales


def assess(setup, outcome, *, loss, num_residuals, sigma=None, status=None, ftol=FTOL, xtol=XTOL):
    """The verdict on an optimiser's outcome and the message that reports it.

    **Arguments:** `setup` (the fit's `Parametrisation`), `outcome` (its `OptimiseOutcome`);
    `loss` and `num_residuals` at the fitted parameters; `sigma`, the observations' noise if
    known; `status`, the `Status` of the solve at the fitted parameters (None: not one solve).

    **Returns:** `(FitVerdict, message)`.
    """
    history = outcome.history
    names, values, scales = _trail_values(setup, outcome.trail, min(WINDOW, len(history) - 1))
    recent = window(history[len(history) - len(values) :], values, names, scales)
    p = sum(int(np.size(v)) for v in setup.physical(outcome.u).values())
    stats = statistics(loss, num_residuals, p, recent, sigma)
    if status is not None and Status(int(status)) is not Status.SUCCESS:
        failed = Status(int(status))
        sentence = (
            f"a solve failed at the fitted parameters ({failed.name}): {failed.message.rstrip('.')}"
        )
        return FitVerdict.SOLVE_FAILED, f"{sentence}; {stats}"
    verdict = judge(outcome.stopped, recent, ftol=ftol, xtol=xtol)
    if verdict is FitVerdict.OPTIMISER_FAILED:
        return verdict, f"{outcome.reason}; {stats}"
    return (
        verdict,
        f"{describe(verdict, recent, steps=outcome.steps, ftol=ftol, xtol=xtol)}; {stats}",
    )


def check_judging(sigma, ftol, xtol) -> None:
    """ValueError unless sigma (None or > 0), ftol and xtol (>= 0) are finite numbers."""
    for name, value, allowed in (("ftol", ftol, ">= 0"), ("xtol", xtol, ">= 0")):
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a finite number {allowed}, got {value!r}.")
    if sigma is not None and not (np.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma must be None or the observations' noise > 0, got {sigma!r}.")

"""Which model fits the data: trajectory fits of competing models compared on one data set.

For each fit of the same observations (n residuals, p fitted numbers, residual sum of squares
RSS), with Gaussian noise of unknown variance the maximised log-likelihood is
-n/2 (ln(2 pi RSS / n) + 1), so

    AIC = n ln(RSS / n) + 2 p,        BIC = n ln(RSS / n) + p ln n

up to a constant shared by every model of the comparison. The model with the smallest value is
preferred; a difference of more than 10 is decisive (Burnham and Anderson 2002). The Akaike
weights exp(-dAIC / 2) / sum are the relative likelihoods.
"""

import dataclasses
import math


@dataclasses.dataclass
class FitSummary:
    """One model's line of a comparison: `rss`, `noise` (sigma estimate), `num_params`,
    `num_residuals`, `aic`, `bic`, `weight` (Akaike weight), `estimates` and `stderr` (by the
    fit's names, "surface.a", "drag.coeffs[0]", ...)."""

    rss: float
    noise: float
    num_params: int
    num_residuals: int
    aic: float
    bic: float
    weight: float
    estimates: dict
    stderr: dict


@dataclasses.dataclass
class ModelComparison:
    """Fits of one data set by several models: `summaries` {name: FitSummary}, `best` (the
    smallest AIC) and `decisive` (whether every other model's AIC is more than 10 above it)."""

    summaries: dict
    best: str
    decisive: bool

    def deviations(self, truth: dict) -> dict:
        """{model: {name: (fitted - true) / stderr}} for the names in truth that it fitted."""
        return {
            name: {
                key: (s.estimates[key] - value) / s.stderr[key]
                for key, value in truth.items()
                if key in s.estimates
            }
            for name, s in self.summaries.items()
        }

    def table(self) -> str:
        """The comparison as a Markdown table (one row a model)."""
        rows = ["| model | RSS | noise | p | AIC | BIC | weight |", "|---|---|---|---|---|---|---|"]
        for name, s in self.summaries.items():
            rows.append(
                f"| {name} | {s.rss:.4g} | {s.noise:.3g} | {s.num_params} | {s.aic:.1f} | "
                f"{s.bic:.1f} | {s.weight:.3g} |"
            )
        return "\n".join(rows)


def compare_fits(fits: dict) -> ModelComparison:
    """Compare `fit_trajectory` results of the same observations by AIC and BIC.

    **Arguments:** `fits`, {name: FitResult} (e.g. {"rubber": ..., "marble": ...}), each from
    `fit_trajectory` on the same t_obs and positions.

    **Returns:** a `ModelComparison`.
    """
    if len(fits) < 2:
        raise ValueError("compare_fits needs at least two fits of the same data.")
    counts = {fit.num_residuals for fit in fits.values()}
    if None in counts or len(counts) != 1:
        raise ValueError(
            "compare_fits needs fit_trajectory results of the same observations (the same "
            f"number of residuals), got {sorted(counts, key=str)}."
        )
    (n,) = counts
    summaries = {}
    for name, fit in fits.items():
        rss, p = 2 * fit.loss, len(fit.stderr)
        log_mean = math.log(max(rss, 1e-300) / n)
        summaries[name] = FitSummary(
            rss, fit.noise, p, n, n * log_mean + 2 * p, n * log_mean + p * math.log(n), 0.0,
            fit.estimates, fit.stderr,
        )  # fmt: skip
    best = min(summaries, key=lambda name: summaries[name].aic)
    floor = summaries[best].aic
    total = sum(math.exp(-(s.aic - floor) / 2) for s in summaries.values())
    for s in summaries.values():
        s.weight = math.exp(-(s.aic - floor) / 2) / total
    decisive = all(s.aic - floor > 10 for name, s in summaries.items() if name != best)
    return ModelComparison(summaries, best, decisive)

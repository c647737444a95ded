"""How a fit ended: the verdict on synthetic histories (a plateau, a stall, a budget spent while
the loss still falls, a failed solve), judged against the definitions written out here."""

import jax.numpy as jnp
import numpy as np
import pytest

import spherejax as sj
from spherejax._fit.optimise import OptimiseOutcome, Parametrisation
from spherejax._fit.verdict import FTOL, WINDOW, XTOL, assess, reduced_chi2, window

FitVerdict = sj.fit.FitVerdict
SETUP = Parametrisation.build(
    sj.RollingSphere(sj.PowerSurface(0.3, 0.0, 2.0)), jnp.asarray([1.0, 0.0, 0.0, 1.0]),
    ("surface.a",), ("phidot",),
)  # fmt: skip


def _outcome(losses, a_values, phidot_values, stopped="budget"):
    """An optimiser's outcome whose trail holds the given physical values after each step."""
    trail = {
        "surface.a": np.asarray(a_values, dtype=float) / 0.3,  # u = a / its starting value
        "phidot": np.asarray(phidot_values, dtype=float),  # its scale is 1: u = phidot
    }
    last = {key: jnp.asarray(value[-1]) for key, value in trail.items()}
    return OptimiseOutcome(last, list(losses), len(losses), False, "", trail, stopped)


def _judge(losses, a, phidot, **kwargs):
    loss = float(losses[-1])
    return assess(SETUP, _outcome(losses, a, phidot), loss=loss, num_residuals=80, **kwargs)


def test_a_plateau_with_settled_parameters_is_converged():
    """The issue's fit: the loss falls to 2.5e-4 by step 6 and stays flat to step 60."""
    steps = np.arange(60)
    losses = 2.5e-4 * (1 + np.exp(-3.0 * steps))
    a = 0.275 + 0.1 * np.exp(-3.0 * steps)
    verdict, message = _judge(losses, a, np.full(60, 1.0))
    assert verdict is FitVerdict.STATIONARY and verdict.converged
    assert message.startswith("converged after 60 steps")
    assert "final loss 0.00025" in message
    # sigma-hat = sqrt(RSS / (n - p)), RSS = 2 loss, n = 80 residuals, p = 2 parameters.
    assert f"sigma-hat {np.sqrt(2 * losses[-1] / 78):.3g}" in message


def test_a_flat_loss_with_a_moving_parameter_has_stalled():
    losses = np.full(30, 1e-3)
    phidot = 1.0 + 1e-2 * np.arange(30)  # moves 1e-2 a step: 0.1 over the window
    verdict, message = _judge(losses, np.full(30, 0.3), phidot)
    assert verdict is FitVerdict.STALLED and not verdict.converged
    relative = (phidot[-1] - phidot[-1 - WINDOW]) / phidot[-1]  # relative to its magnitude
    assert f"phidot still moves by {relative:.1e}" in message
    assert f"over the last {WINDOW} steps {relative:.2g} (phidot)" in message


def test_a_budget_spent_while_falling_says_by_how_much():
    losses = np.geomspace(1.0, 1e-3, 40)  # falling by a factor 1e-3 ** (1/39) a step
    verdict, message = _judge(losses, np.linspace(0.2, 0.3, 40), np.full(40, 1.0))
    assert verdict is FitVerdict.BUDGET and not verdict.converged
    fall = 1 - losses[-1] / losses[-1 - WINDOW]
    assert message.startswith(f"no convergence within 40 steps: the loss was still falling, by "
                              f"{fall:.1e} (relative) over the last {WINDOW}")  # fmt: skip


def test_a_failed_solve_is_named_with_its_status():
    losses = np.full(20, 1e-3)
    verdict, message = _judge(losses, np.full(20, 0.3), np.ones(20), status=sj.Status.MAX_STEPS)
    assert verdict is FitVerdict.SOLVE_FAILED and not verdict.converged
    assert "a solve failed at the fitted parameters (MAX_STEPS)" in message


def test_the_optimisers_own_tests_and_failures():
    out = _outcome(np.full(3, 1e-3), np.full(3, 0.3), np.ones(3), stopped="small_step")
    verdict, message = assess(SETUP, out, loss=1e-3, num_residuals=80)
    assert verdict is FitVerdict.SMALL_STEP and verdict.converged
    out = _outcome(np.full(3, 1e-3), np.full(3, 0.3), np.ones(3), stopped="failed")
    out.reason = "the optimiser produced a non-finite step"
    verdict, message = assess(SETUP, out, loss=1e-3, num_residuals=80)
    assert verdict is FitVerdict.OPTIMISER_FAILED and message.startswith(out.reason)


def test_reduced_chi_square_against_its_definition():
    rng = np.random.default_rng(0)
    residuals = rng.normal(0.0, 0.01, 200)
    loss = 0.5 * np.sum(residuals**2)
    expected = np.sum(residuals**2) / ((200 - 3) * 0.01**2)
    assert reduced_chi2(loss, 200, 3, 0.01) == pytest.approx(expected, rel=1e-14)
    losses = np.full(20, loss)
    _, message = _judge(losses, np.full(20, 0.3), np.ones(20), sigma=0.01)
    assert f"reduced chi^2 {np.sum(residuals**2) / (78 * 0.01**2):.3g}" in message


def test_window_measures_changes_relative_to_magnitude_or_scale():
    params = np.stack([np.full(12, 1e-9), np.linspace(2.0, 2.2, 12)], axis=1)
    recent = window(np.full(12, 1.0), params, ["tiny", "big"], np.asarray([1.0, 2.0]))
    assert recent.steps == WINDOW and recent.param_name == "big"
    assert recent.param_change == pytest.approx((2.2 - (2.0 + 0.2 / 11)) / 2.2, rel=1e-12)
    assert recent.loss_change == 0.0 and FTOL > 0 and XTOL > 0


def test_bad_tolerances_are_refused():
    case = sj.cases.special_case(1)
    for kwargs, match in (({"sigma": -1.0}, "sigma must be"), ({"ftol": np.nan}, "ftol must")):
        with pytest.raises(ValueError, match=match):
            sj.fit.fit_trajectory(
                case.model, case.y0, np.asarray([0.0, 1.0]), np.zeros((2, 2)), **kwargs
            )


def test_a_fit_whose_solve_fails_says_so_with_its_status():
    """The real path: the status of the solve at the fitted parameters reaches the verdict."""
    case = sj.cases.special_case(1)
    t_obs = np.linspace(0.0, 1.0, 5)
    result = sj.fit.fit_trajectory(
        case.model, case.y0, t_obs, np.zeros((5, 2)), params=("surface.a",), fit_y0=False,
        steps=1, progress=False, solve_options=sj.SolveOptions(max_steps=2),
    )  # fmt: skip
    assert result.verdict is FitVerdict.SOLVE_FAILED and not result.converged
    assert "(MAX_STEPS)" in result.message and np.isfinite(result.loss)

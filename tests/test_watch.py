"""Every stop fires at its true time: against an independent Newtonian reference in scipy."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest
from newton_reference import HARD_CASE, WELL, first_stop, liftoff_cases

import spherejax as sj
from spherejax import Status
from spherejax._models.stops import all_stops
from spherejax._solve.kernel import status_from_result
from spherejax._solve.watch import (
    _ERROR_SHAPE,
    NODES,
    SAMPLES,
    BracketingBisection,
    _hermite_weights,
    interval_errors,
)

STATUS_OF_KIND = {
    "liftoff": Status.LIFTOFF,
    "steep": Status.SINGULAR,
    "axis": Status.SINGULAR,
    "end": Status.SUCCESS,
}


def _model(case):
    (a, n, h), coeffs = case["surface"], case["coeffs"]
    surface = sj.PowerSurface(a[0], h, n[0]) if len(a) == 1 else sj.PowerSumSurface(a, n, h)
    drag = sj.PowerSeriesDrag(coeffs) if coeffs else None
    return sj.RollingSphere(surface, k=case["k"], g=case["g"], m=case["m"], drag=drag)


def test_the_missed_liftoff_on_the_gravity_well():
    # Found by a sweep: N has a minimum inside the step that crosses zero, so Newton's method
    # started at the step's end left the bracket and the solve was reported NONFINITE.
    y0 = (15.3548387, 0.0, 0.0, 1.90194410e-03)
    model = _model(HARD_CASE)
    traj = sj.simulate(model, jnp.asarray(y0), 300.0, num_points=2)
    reference = first_stop(**dict(HARD_CASE, y0_polar=y0))
    assert traj.status == Status.LIFTOFF and reference.kind == "liftoff", traj.message
    assert abs(float(traj.t_end) - reference.t) < 1e-8
    assert abs(float(traj.t_end) - 79.7641589) < 1e-8  # the scipy value
    assert abs(float(model.normal_force(traj.y_end))) < 1e-9
    np.testing.assert_allclose(traj.y_end[0], reference.state_polar[0], rtol=1e-8)


def test_500_stops_match_the_newtonian_reference():
    cases = liftoff_cases(500)
    groups: dict[tuple, list[int]] = {}
    for i, case in enumerate(cases):
        key = (case["surface"], case["k"], case["coeffs"], case["t1"])
        groups.setdefault(key, []).append(i)
    kinds, mismatches, worst = {}, [], 0.0
    for rows in groups.values():
        model = _model(cases[rows[0]])
        y0s = jnp.asarray([cases[i]["y0_polar"] for i in rows])
        traj = sj.simulate(model, y0s, cases[rows[0]]["t1"], num_points=2, rtol=1e-12, atol=1e-14)
        for j, i in enumerate(rows):
            reference = first_stop(**cases[i])
            kinds[reference.kind] = kinds.get(reference.kind, 0) + 1
            status, t_end = Status(int(traj.status[j])), float(traj.t_end[j])
            error = abs(t_end - reference.t)
            worst = max(worst, error)
            if status != STATUS_OF_KIND[reference.kind] or error > 1e-8:
                mismatches.append(f"case {i}: {reference}, library {status.name} at {t_end!r}")
            if status == Status.LIFTOFF and t_end > 0:  # at t0: N < 0 at the start
                assert abs(float(model.normal_force(traj.y_end[j]))) < 1e-9, cases[i]
    print(f"reference kinds {kinds}; worst time error {worst:.2e}")
    assert not mismatches, "\n".join(mismatches)
    assert 0.4 < kinds["liftoff"] / len(cases) < 0.6


def test_a_dip_below_zero_within_one_step_is_caught():
    # Just below the angular momentum at which the sphere stops lifting off, N turns negative
    # for a moment at the pericentre: for 0.013 s, near the end of a 0.13 s step whose ends are
    # both positive at the default tolerances. Only the check inside the step sees it.
    ref_case = dict(HARD_CASE, t1=12.0)
    rho0, low, high = 2.0, 0.2, 0.3
    for _ in range(40):  # bisect for the last angular momentum that lifts off
        mid = 0.5 * (low + high)
        stop = first_stop(**dict(ref_case, y0_polar=(rho0, 0.0, 0.0, mid / rho0**2)))
        low, high = (mid, high) if stop.kind == "liftoff" else (low, mid)
    y0 = (rho0, 0.0, 0.0, low * (1 - 1e-4) / rho0**2)
    reference = first_stop(**dict(ref_case, y0_polar=y0))
    assert reference.kind == "liftoff"
    model = _model(ref_case)
    for rtol, tolerance in ((1e-10, 1e-8), (1e-6, 1e-4)):
        traj = sj.simulate(model, jnp.asarray(y0), 12.0, num_points=2, rtol=rtol, atol=rtol / 100)
        assert traj.status == Status.LIFTOFF, (rtol, traj.message)
        assert abs(float(traj.t_end) - reference.t) < tolerance, rtol


@pytest.mark.parametrize("flip", [False, True])
def test_the_bracketing_bisection_stops_on_the_brackets_width_whatever_the_slope(flip):
    # Closed forms: sqrt(2) for t^2 - 2, and 1.001 for a line of slope 1e30 (where |f| < atol,
    # which optimistix's own Bisection also asks, is never met in float64).
    sign = -1.0 if flip else 1.0
    finder = BracketingBisection(rtol=1e-14, atol=1e-14, flip=flip)
    for f, root in ((lambda t: t**2 - 2, np.sqrt(2)), (lambda t: 1e30 * (t - 1.001), 1.001)):
        solution = optx.root_find(
            lambda t, fn: sign * fn(t), finder, jnp.asarray(1.5), f,
            options=dict(lower=1.0, upper=2.0), throw=False, max_steps=200,
        )  # fmt: skip
        assert solution.result == optx.RESULTS.successful
        assert abs(float(solution.value) - root) < 4e-14
        assert int(solution.stats["num_steps"]) < 60


@pytest.mark.parametrize(
    "result, expected",
    [
        (diffrax.RESULTS.successful, Status.SUCCESS),
        (diffrax.RESULTS.max_steps_reached, Status.MAX_STEPS),
        (diffrax.RESULTS.dt_min_reached, Status.NONFINITE),
        (diffrax.RESULTS.event_occurred, Status.LIFTOFF),
        (diffrax.RESULTS.promote(optx.RESULTS.nonlinear_max_steps_reached), "not located"),
        (diffrax.RESULTS.promote(optx.RESULTS.nonlinear_divergence), "not located"),
    ],
)
def test_a_failed_root_find_is_not_called_nonfinite(result, expected):
    status = Status(int(status_from_result(result, jnp.asarray(Status.LIFTOFF))))
    if expected == "not located":
        assert status == Status.EVENT_NOT_LOCATED and "root finder" in status.message
    else:
        assert status == expected


def test_user_events_fire_in_either_direction_and_a_zero_start_is_not_watched():
    model = _model(dict(HARD_CASE, surface=WELL))
    y0 = jnp.asarray([2.0, 0.0, 0.0, 0.3])
    upward = sj.simulate(model, y0, 50.0, events=[lambda t, y, m: y[2] - 1.0], num_points=2)
    downward = sj.simulate(model, y0, 50.0, events=[lambda t, y, m: 1.0 - y[2]], num_points=2)
    assert upward.status == downward.status == Status.EVENT
    np.testing.assert_allclose(upward.t_end, downward.t_end, rtol=1e-14)
    np.testing.assert_allclose(upward.y_end[2], 1.0, rtol=1e-13)
    # phi is exactly 0 at t0: that event is not watched, and the lift-off still is.
    at_zero = sj.simulate(model, y0, 50.0, events=[lambda t, y, m: y[2]], num_points=2)
    alone = sj.simulate(model, y0, 50.0, num_points=2)
    assert at_zero.status == alone.status and float(at_zero.t_end) == float(alone.t_end)


def _fuzz_rows(count: int, seed: int = 1):
    """Random surfaces z = a (rho - h)**n, inertia factors and states, as sweep inputs."""
    rng = np.random.default_rng(seed)
    params = {
        "surface.a": rng.uniform(-1.5, 1.5, count),
        "surface.n": rng.choice([-2.0, -1.0, -1 / 3, 0.5, 1.0, 1.5, 2.0, 3.0], count),
        "surface.h": rng.uniform(0.0, 0.5, count),
        "k": rng.uniform(0.0, 2 / 3, count),
    }
    low, high = (0.05, -1.0, 0.0, -2.0), (3.0, 1.0, 2 * np.pi, 2.0)
    y0s = rng.uniform(low, high, (count, 4))
    y0s[:, 0] += params["surface.h"]
    return y0s, params


def nonfinite_cause(model, t_end, y_end) -> str:
    """Why a solve ended NONFINITE at y_end: a stop it missed, or why the field gave out there.

    "missed stop": a stop condition is at or past zero (N within 1e-9 of its scale).
    "field non-finite": the vector field is NaN or infinite within 1e-6 natural times ahead.
    "precision exhausted": the natural time scale is below 1e-12 of t_end (float64 runs out).
    """
    scales = np.asarray(model.natural_scales(y_end))
    acceleration = float(model.g) + scales[0] * scales[3] ** 2
    conditions = [float(s.condition(t_end, y_end, model)) for s in all_stops(model, ())]
    if conditions[0] <= 1e-9 * float(model.m) * acceleration or min(conditions[1:]) <= 0:
        return "missed stop"
    field = model.vector_field(t_end, y_end)
    ahead = [y_end + tau / scales[3] * field for tau in (1e-12, 1e-9, 1e-6)]
    if not all(np.all(np.isfinite(model.vector_field(t_end, y))) for y in [y_end, *ahead]):
        return "field non-finite"
    if 1 / scales[3] < 1e-12 * abs(float(t_end)):
        return "precision exhausted"
    return "other"


def _fuzz_model(a, h, n, k):
    return sj.RollingSphere(sj.PowerSurface(a, h, n), k=k)


def test_fuzz_sweep_no_stop_is_missed_and_nonfinite_rows_have_a_cause():
    y0s, params = _fuzz_rows(10_000)
    base = _model(HARD_CASE)
    result = sj.sweep(base, y0s, 10.0, params=params, num_points=2, progress=False)
    statuses, t_end = np.asarray(result.status), np.asarray(result.t_end)
    row_params = [params[p] for p in ("surface.a", "surface.h", "surface.n", "k")]
    normal = np.asarray(
        jax.jit(jax.vmap(lambda a, h, n, k, y: _fuzz_model(a, h, n, k).normal_force(y)))(
            *row_params, result.final
        )
    )
    solved = statuses != Status.INVALID_INPUT
    lifts = solved & (statuses == Status.LIFTOFF) & (t_end > 0)  # at t0: N < 0 at the start
    others = solved & (statuses != Status.LIFTOFF)
    assert np.all(np.abs(normal[lifts]) < 1e-9), np.flatnonzero(lifts & (np.abs(normal) >= 1e-9))
    # Only a lift-off may end on a state that the sphere has left.
    assert np.all(normal[others] > -1e-12), np.flatnonzero(others & (normal <= -1e-12))
    causes = {}
    for i in np.flatnonzero(statuses == Status.NONFINITE):
        model = _fuzz_model(*(values[i] for values in row_params))
        cause = nonfinite_cause(model, t_end[i], jnp.asarray(result.final[i]))
        causes.setdefault(cause, []).append(int(i))
    counts = {
        Status(int(c)).name: int(n)
        for c, n in zip(*np.unique(statuses, return_counts=True), strict=True)
    }
    by_cause = {cause: len(rows) for cause, rows in causes.items()}
    print(f"fuzz sweep statuses {counts}; NONFINITE rows by cause {by_cause}")
    assert "missed stop" not in causes, causes["missed stop"][:10]
    assert "other" not in causes, causes["other"][:10]


def _at_guard_points(coefficients):
    """Polynomials (a column of coefficients each, as conditions): their values and slopes at the
    guard's nodes (stacked as the guard stacks them), the guard's Hermite points from those, and
    the polynomials' exact values at the same points."""
    poly = np.polynomial.polynomial
    nodes = np.linspace(0.0, 1.0, NODES)
    values = poly.polyval(nodes, coefficients).T
    rates = poly.polyval(nodes, poly.polyder(coefficients)).T
    stacked = np.concatenate([values, rates / (NODES - 1)])
    times = np.concatenate([np.arange((NODES - 1) * SAMPLES) / SAMPLES / (NODES - 1), [1.0]])
    exact = poly.polyval(times, coefficients).T
    return stacked, _hermite_weights(NODES, SAMPLES) @ stacked, exact


def test_the_guards_hermite_points_reproduce_a_cubic():
    """The guard's matrix of Hermite weights gives a cubic's values at its points exactly, from
    the cubic's values and slopes at the nodes (spacing times its rate)."""
    coefficients = np.random.default_rng(1).normal(size=(4, 3))  # three cubics, as conditions
    _, points, expected = _at_guard_points(coefficients)
    np.testing.assert_allclose(points, expected, rtol=0, atol=1e-14)


def test_the_guards_error_allowance_is_a_quartics_hermite_error():
    """For a quartic, f'''' is constant, so the error of the guard's cubic Hermite interpolant is
    f''''/4! s² (1 - s)² h⁴ on each interval of length h: the allowance is that error exactly."""
    coefficients = np.random.default_rng(2).normal(size=(5, 3))  # three quartics
    stacked, points, exact = _at_guard_points(coefficients)
    allowance = _ERROR_SHAPE @ np.asarray(interval_errors(jnp.asarray(stacked)))
    error = np.abs(points - exact)
    np.testing.assert_allclose(allowance, error, rtol=1e-9, atol=1e-15)
    assert np.all(error[SAMPLES // 2 :: SAMPLES][: NODES - 1] > 1e-6)  # the check can fail

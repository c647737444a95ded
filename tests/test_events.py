"""Stops and failure reporting: the singular centre, failure isolation, and a fuzz over inputs."""

import json
import os
import time
import warnings

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import scipy_event_time
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import spherejax as sj
from spherejax import Status
from spherejax._models.stops import MAX_SLOPE


def test_case_7_falls_into_the_centre_at_the_slope_root():
    case = sj.cases.special_case(7)
    traj = sj.simulate(case.model, case.y0, case.t1)
    assert traj.status == Status.SINGULAR and "singular centre" in traj.message
    np.testing.assert_allclose(abs(float(case.model.surface.slope(traj.y_end[0]))), MAX_SLOPE)
    a, h, n = -0.1, 0.08, -1 / 3

    def steep(t, y):
        return np.log(MAX_SLOPE) - np.log(abs(a * n * (y[0] - h) ** (n - 1)))

    root = scipy_event_time(case.y0, case.t1, steep, a, h, n, 0.5, 1.0, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(traj.t_end, root, rtol=1e-6)
    assert np.all(np.isnan(traj.ys[np.asarray(traj.t) > float(traj.t_end)]))


def test_edge_of_a_fractional_domain_is_singular():
    # z = (rho - 1)^1.5 is defined for rho >= 1 with a finite slope there; rolling inwards ends.
    model = sj.RollingSphere(sj.PowerSurface(1.0, 1.0, 1.5), k=0.4)
    traj = sj.simulate(model, jnp.array([2.0, -1.0, 0.0, 0.1]), 10.0)
    assert traj.status == Status.SINGULAR and "edge of the surface's domain" in traj.message
    np.testing.assert_allclose(traj.y_end[0], 1.0, atol=1e-9)


def test_one_failing_element_leaves_the_others_exactly_as_alone():
    good = sj.cases.special_case(3)
    y0s = jnp.stack([good.y0, good.y0 * 1.01])
    mixed = jnp.stack([good.y0, jnp.array([1.3, 0.5, 0.1, 3.0]), good.y0 * 1.01])  # 2nd lifts off
    clean = sj.simulate(good.model, y0s, 20.0, num_points=21)
    dirty = sj.simulate(good.model, mixed, 20.0, num_points=21, max_steps=100_000)
    assert list(np.asarray(dirty.status)) == [Status.SUCCESS, Status.LIFTOFF, Status.SUCCESS]
    np.testing.assert_array_equal(dirty.ys[jnp.array([0, 2])], clean.ys)
    np.testing.assert_array_equal(dirty.num_steps[jnp.array([0, 2])], clean.num_steps)


# The fuzz report reads what the fuzz recorded: both run on one worker, in order.
pytestmark = pytest.mark.xdist_group("events")

FUZZ_LOG = os.environ.get("SPHEREJAX_FUZZ_LOG")
_outcomes: dict[str, int] = {}


def _record(outcome):
    _outcomes[outcome] = _outcomes.get(outcome, 0) + 1


# Mostly ordinary values, one draw in four an extreme or invalid one.
finite_or_not = st.one_of(
    st.floats(-5, 5),
    st.floats(0.1, 3),
    st.floats(-3, -0.1),
    st.sampled_from([0.0, np.nan, np.inf, -np.inf, 1e-300, 1e300]),
)


@settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(
    a=finite_or_not,
    h=st.one_of(st.floats(-1, 2), st.floats(-1, 0.5), st.floats(-0.5, 0.5), st.just(np.nan)),
    n=st.one_of(st.floats(-3, 4), st.sampled_from([-1.0, 0.0, 1.0, 2.0, 0.5, -1 / 3])),
    k=st.floats(-1.2, 0.9),
    g=st.floats(-0.5, 10),
    m=st.floats(-0.3, 3),
    coeffs=st.lists(st.floats(-0.02, 0.5), max_size=3),
    y0=st.lists(finite_or_not, min_size=4, max_size=4),
    batched=st.booleans(),
)
def test_fuzz_every_outcome_is_a_value_error_or_a_status(a, h, n, k, g, m, coeffs, y0, batched):
    start = time.perf_counter()
    try:
        drag = sj.PowerSeriesDrag(coeffs) if coeffs else None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # k outside [0, 2/3]: tested elsewhere
            model = sj.RollingSphere(sj.PowerSurface(a, h, n), k=k, g=g, m=m, drag=drag)
    except ValueError:
        _record("ValueError at construction")
        return
    y = jnp.asarray([y0, [1.0, 0.1, 0.0, 0.5]]) if batched else jnp.asarray(y0)
    try:
        traj = sj.simulate(model, y, 5.0, num_points=11, max_steps=5_000)
    except ValueError:
        _record("ValueError at simulate (invalid unbatched y0)")
        return
    statuses = np.atleast_1d(np.asarray(traj.status))
    ys = np.asarray(traj.ys).reshape(len(statuses), 11, 4)
    t_end = np.atleast_1d(np.asarray(traj.t_end))
    for status, samples, end in zip(statuses, ys, t_end, strict=True):
        _record(Status(int(status)).name)
        assert np.isfinite(end)
        reached = np.asarray(traj.t) <= end
        if status == Status.SUCCESS:
            assert np.all(np.isfinite(samples)) and end == 5.0
        elif status != Status.INVALID_INPUT:
            assert np.all(np.isfinite(samples[reached])), Status(int(status)).name
            assert np.all(np.isnan(samples[~reached]))
    assert time.perf_counter() - start < 60


def test_fuzz_report():
    """Runs after the fuzz: the counts go to $SPHEREJAX_FUZZ_LOG when set (for the notes)."""
    assert sum(_outcomes.values()) > 0
    if FUZZ_LOG:
        with open(FUZZ_LOG, "w") as handle:
            json.dump(_outcomes, handle, indent=2)

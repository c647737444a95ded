"""A property test: every analysis answer against integration, on random surfaces and states.

For random power, power-sum and function surfaces, and starts that are near-circular
(amplitudes down to 0), within 1e-9 of a separatrix, on slowly decaying wells (n in (-1, 0)) or
anywhere, the answers of `spherejax.analysis` must agree with `simulate`:

- LIFTS_OFF: the solve stops with LIFTOFF at the predicted radius and time;
- BOUND: after one radial period (the quadrature's) rho is back at rho0 and phi
  has advanced by the apsidal angle, and in between rho stays within the turning points (over
  60 time units only where the period exceeds 1e4);
- FALLS and ESCAPES: rho stays on the side of the one turning point, and nothing lifts off.

The starts are near-circular (amplitude 0 or 1e-8 ... 1e-2), 1e-9 on either side of the fall
and the escape separatrices, fast (radial speeds of 2 to 6.5: lift-off over a convex rim), or
anywhere.

Each failure prints its surface, state and the analysis' answers. The examples are derandomized
so that CI sees the same ones; the search space is the one described above.
"""

import jax.numpy as jnp
import numpy as np
from hypothesis import HealthCheck, event, given, note, settings
from hypothesis import strategies as st

import spherejax as sj
from spherejax import Status, analysis
from spherejax._analysis.orbits import Motion
from spherejax._models.stops import MAX_SLOPE

TIGHT = {"rtol": 1e-12, "atol": 1e-14}
HORIZON = 60.0  # time units (g = 1, lengths of order 1) for orbits that do not return
LONGEST = 1e4  # longer radial periods (1e-9 below an escape separatrix: up to 1e13) are only
# checked over HORIZON: over them the solver's energy error, 1e-12 of the kinetic energy, is
# no longer small beside E - V(inf)
SETTINGS = settings(
    max_examples=15,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


def _saturating(rho, p):
    """A bowl that flattens: z = p0 rho^2 / (1 + p1 rho^2) -> p0 / p1 (extrapolated limit)."""
    return p[0] * rho**2 / (1 + p[1] * rho**2)


def _gaussian_well(rho, p):
    """z = -p0 exp(-rho^2 / p1^2): a well with a limit the extrapolation sees exactly (0)."""
    return -p[0] * jnp.exp(-(rho**2) / p[1] ** 2)


power_surfaces = st.one_of(
    st.builds(  # wells, slowly decaying ones included
        sj.PowerSurface,
        a=st.floats(-1.0, -0.05),
        h=st.floats(0.0, 0.2),
        n=st.floats(-1.5, -0.05),
    ),
    st.builds(sj.PowerSurface, a=st.floats(0.2, 1.5), h=st.just(0.0), n=st.floats(0.5, 3.0)),
)
power_sum_surfaces = st.builds(  # a bowl with a well at its centre (an edge at h > 0)
    lambda a1, n1, a2, n2, h: sj.PowerSumSurface([a1, a2], [n1, n2], h),
    st.floats(0.05, 0.5),
    st.floats(1.0, 2.5),
    st.floats(-1.0, -0.1),
    st.floats(-1.0, -0.2),
    st.floats(0.0, 0.2),
)
function_surfaces = st.one_of(
    st.builds(
        lambda p0, p1: sj.FunctionSurface(_saturating, (p0, p1)),
        st.floats(0.2, 1.0),
        st.floats(0.2, 1.0),
    ),
    st.builds(
        lambda p0, p1: sj.FunctionSurface(_gaussian_well, (p0, p1)),
        st.floats(0.2, 1.0),
        st.floats(0.5, 2.0),
    ),
)


def _start(model, rho0, kind, amount, sign):
    """A start of the given kind at rho0, or None where that kind does not exist there."""
    if kind == "near-circular":
        phidot = float(analysis.circular_phidot(model, rho0))
        if not np.isfinite(phidot) or not bool(analysis.circular_orbit_stable(model, rho0)):
            return None
        amplitude = 0.0 if amount < -8.5 else 10.0**amount  # 0 and 1e-8 ... 1e-2
        return jnp.array([rho0, amplitude * rho0 * phidot, 0.0, phidot])
    if kind in ("fall", "escape"):
        fall, escape = (float(x) for x in analysis.critical_phidot(model, rho0, 0.0))
        critical = fall if kind == "fall" else escape
        if not np.isfinite(critical) or critical == 0.0:
            return None
        return jnp.array([rho0, 0.0, 0.0, critical * (1 + sign * 1e-9)])
    if kind == "fast":  # over a well's convex rim, N < 0 soon (or at once): lift-off
        return jnp.array([rho0, sign * (2.0 - amount / 2), 0.0, 10.0 ** (amount / 8)])
    return jnp.array([rho0, sign * 10.0 ** (amount / 4), 0.0, 10.0 ** (amount / 8)])


def _check_against_integration(model, y0, separatrix):
    motion = analysis.classify(model, y0)
    event(motion.name)
    rho_min, rho_max = (float(x) for x in analysis.turning_points(model, y0))
    rho_l, t_l = (float(x) for x in analysis.liftoff(model, y0))
    period, angle = (
        float(analysis.radial_period(model, y0)),
        float(analysis.apsidal_angle(model, y0)),
    )
    note(f"surface={model.surface}\ny0={np.asarray(y0).tolist()}")
    note(f"{motion!r}, turning points ({rho_min}, {rho_max}), lift-off ({rho_l}, {t_l})")
    note(f"radial period {period}, apsidal angle {angle}")
    if motion == Motion.LIFTS_OFF:
        end = max(1.5 * t_l, 1e-6)
        traj = sj.simulate(model, y0, end, ts=jnp.linspace(0.0, end, 4), **TIGHT)
        note(f"simulate: {traj.status!r} at t = {float(traj.t_end)}")
        if traj.status == Status.SINGULAR:  # the simulator's guard stops where f' > 1e4 first
            assert abs(float(model.surface.slope(rho_l))) > MAX_SLOPE
            return
        assert traj.status == Status.LIFTOFF
        np.testing.assert_allclose(traj.t_end, t_l, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(traj.y_end[0], rho_l, rtol=1e-7)
        return
    bound = motion == Motion.BOUND and period <= LONGEST
    end = period if bound else HORIZON
    traj = sj.simulate(model, y0, end, ts=jnp.linspace(end / 4, end, 4), **TIGHT)
    note(f"simulate: {traj.status!r} at t = {float(traj.t_end)}, rho = {traj.rho.tolist()}")
    assert traj.status != Status.LIFTOFF
    reached = np.asarray(traj.rho)[np.isfinite(traj.rho)]
    if np.isfinite(rho_max):
        assert np.all(reached <= rho_max * (1 + 1e-8))
    if np.isfinite(rho_min):
        assert np.all(reached >= rho_min * (1 - 1e-8))
    if bound:
        if traj.status == Status.SINGULAR:  # the simulator's guard, where f' > 1e4 on the orbit
            assert abs(float(model.surface.slope(rho_min))) > MAX_SLOPE
            return
        assert traj.status == Status.SUCCESS
        width = rho_max - rho_min
        np.testing.assert_allclose(traj.rho[-1], y0[0], atol=1e-6 * width + 1e-10 * rho_max)
        # 1e-9 from a separatrix the solver's energy error (1e-12 of the kinetic energy) is 1e-3
        # of E's distance to it, and the time spent near the barrier's top goes like its log
        np.testing.assert_allclose(traj.phi[-1] - y0[2], angle, rtol=1e-4 if separatrix else 1e-7)
    elif motion == Motion.ESCAPES and traj.status == Status.SUCCESS:
        assert float(traj.rho[-1]) > float(y0[0]) or float(traj.rhodot[-1]) > 0


starts = st.tuples(
    st.floats(0.3, 2.0),
    st.sampled_from(["near-circular", "fall", "escape", "fast", "anywhere"]),
    st.floats(-9.0, -2.0),
    st.sampled_from([-1.0, 1.0]),
)


def _property(surface, start):
    rho0, kind, amount, sign = start
    model = sj.RollingSphere(surface, k=0.4, g=1.0)
    rho0 = rho0 + float(model.surface.inner_edge())
    y0 = _start(model, rho0, kind, amount, sign)
    if y0 is None or not bool(model.valid_state(y0)):
        event("no such start")
        return
    event(kind)
    _check_against_integration(model, y0, separatrix=kind in ("fall", "escape"))


@SETTINGS
@given(surface=power_surfaces, start=starts)
def test_analysis_agrees_with_integration_on_power_surfaces(surface, start):
    _property(surface, start)


@SETTINGS
@given(surface=power_sum_surfaces, start=starts)
def test_analysis_agrees_with_integration_on_power_sums(surface, start):
    _property(surface, start)


@SETTINGS
@given(surface=function_surfaces, start=starts)
def test_analysis_agrees_with_integration_on_function_surfaces(surface, start):
    _property(surface, start)

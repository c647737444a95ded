"""Orbit analysis against accurate simulation (apocentre events), closed forms, separatrices."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import spherejax as sj
from spherejax import Status, analysis
from spherejax._analysis import orbits
from spherejax._analysis.orbits import Motion

TIGHT = {"rtol": 1e-12, "atol": 1e-14}

ORBITS = [
    ("cone, case 1", sj.cases.special_case(1)),
    ("n = 0.5, case 2", sj.cases.special_case(2)),
    ("valley, case 3", sj.cases.special_case(3)),
    ("cubic, case 4", sj.cases.special_case(4)),
    ("gravity well, orbit 5", sj.cases.elliptic_orbit(5)),
]


@pytest.mark.parametrize("name, case", ORBITS, ids=[name for name, _ in ORBITS])
def test_quadratures_match_simulation_to_1e_6(name, case):
    model, y0 = case.model, case.y0
    rho_min, rho_max = analysis.turning_points(model, y0)
    measured = analysis.measure_orbit(model, y0, **TIGHT)
    np.testing.assert_allclose(measured["rho_min"], rho_min, rtol=1e-6)
    np.testing.assert_allclose(measured["rho_max"], rho_max, rtol=1e-6)
    np.testing.assert_allclose(
        measured["radial_period"], analysis.radial_period(model, y0), rtol=1e-6
    )
    np.testing.assert_allclose(
        measured["apsidal_angle"], analysis.apsidal_angle(model, y0), rtol=1e-6
    )
    assert analysis.classify(model, y0) == Motion.BOUND


def test_turning_points_are_roots_of_the_effective_potential():
    case = sj.cases.special_case(4)
    model, y0 = case.model, case.y0
    rho_min, rho_max = analysis.turning_points(model, y0)
    lz = model.angular_momentum(y0)
    energy = model.energy(y0)
    for rho in (rho_min, rho_max):
        np.testing.assert_allclose(analysis.effective_potential(model, rho, lz), energy, rtol=1e-12)
    # Cone: V_eff = 0.7 * 9 / rho^2 + rho = 8.7 has the root rho_max = 8.615... (E, L_z of case 1).
    one = sj.cases.special_case(1)
    _, top = analysis.turning_points(one.model, one.y0)
    np.testing.assert_allclose(0.7 * 9 / top**2 + top, 8.7, rtol=1e-13)


@pytest.mark.parametrize(
    "surface, rho",
    [
        (sj.PowerSurface(1.0, 0.0, 1.0), 1.3),
        (sj.PowerSurface(1.0, 0.0, 0.5), 0.7),
        (sj.PowerSurface(1.0, 2.0, 2.0), 2.6),
        (sj.PowerSurface(-1.0, 0.0, -1.0), 3.0),
        (sj.PowerSurface(-0.1, 0.08, -1 / 3), 0.5),
    ],
)
def test_near_circular_apsidal_angle_matches_the_small_oscillation_formula(surface, rho):
    model = sj.RollingSphere(surface, k=0.4, g=1.0)
    phidot = analysis.circular_phidot(model, rho)
    assert bool(analysis.circular_orbit_stable(model, rho))
    y0 = jnp.array([rho, 1e-3 * rho * phidot, 0.0, phidot])  # corrections O(amplitude^2)
    expected = analysis.small_oscillation_apsidal_angle(model, rho)
    np.testing.assert_allclose(analysis.apsidal_angle(model, y0), expected, rtol=1e-6)
    # On the cone f' = 1, f'' = 0: 2 pi sqrt(2/3), independent of the radius.
    if float(surface.n) == 1.0:
        np.testing.assert_allclose(expected, 2 * np.pi * np.sqrt(2 / 3), rtol=1e-14)


SIX = sj.cases.special_case(6).model.surface


@pytest.mark.parametrize(
    "surface, rho, rolling",
    [
        (SIX, 0.5, "rubber"),
        (sj.PowerSurface(1.0, 2.0, 2.0), 2.6, "rubber"),
        (SIX, 0.5, "marble"),
    ],
    ids=["surface 6", "valley", "marble on surface 6"],
)
def test_near_circular_quadratures_are_continuous_down_to_the_circular_orbit(surface, rho, rolling):
    """E - V_eff is never formed as a difference: the apsidal angle and the radial period hold
    full precision from amplitude 1e-2 down to 0, where they meet the small-oscillation limit."""
    model = sj.RollingSphere(surface, k=0.5, g=1.0, rolling=rolling)
    phidot = float(analysis.circular_phidot(model, rho))
    limit = float(analysis.small_oscillation_apsidal_angle(model, rho))
    deviations = {}
    for amplitude in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 0.0):
        y0 = np.zeros(len(model.state_names))
        y0[[0, 1, 3]] = rho, amplitude * rho * phidot, phidot
        angle, period = analysis.apsidal_angle(model, y0), analysis.radial_period(model, y0)
        deviations[amplitude] = (float(angle) / limit - 1, float(period) * phidot / limit - 1)
    # the deviation is quadratic in the amplitude, with no noise floor above 1e-15
    ratios = np.array([np.array(deviations[a]) / a**2 for a in (1e-3, 1e-4, 1e-5)])
    np.testing.assert_allclose(ratios, np.broadcast_to(ratios[0], ratios.shape), rtol=2e-3)
    assert np.all(np.abs(deviations[1e-6]) < 1e-12) and np.all(np.abs(deviations[0.0]) < 1e-13)
    if rolling == "rubber":  # integration at 1e-2 (apocentre events)
        y0 = jnp.array([rho, 1e-2 * rho * phidot, 0.0, phidot])
        measured = analysis.measure_orbit(model, y0, **TIGHT)
        np.testing.assert_allclose(
            measured["apsidal_angle"], analysis.apsidal_angle(model, y0), rtol=1e-9
        )


def test_both_forms_of_the_excess_agree_where_they_meet():
    """E/m - U is formed without cancellation within a quarter of the way from rho0 to the edge
    (from U'), and as a difference beyond: at the window's edge the two agree to rounding."""
    from spherejax._analysis.orbit import Orbit

    for case in (sj.cases.special_case(3), sj.cases.special_case(6), sj.cases.elliptic_orbit(5)):
        model, y0 = case.model, case.y0
        orbit = Orbit(model, y0)
        rho0 = float(y0[0])
        window = (rho0 - float(model.surface.inner_edge())) / 4
        scale = abs(float(model.kinetic_energy(y0))) + abs(float(model.potential_energy(y0)))
        for side in (-1.0, 1.0):
            inside = rho0 + side * window * (1 - 1e-12)  # just inside the window
            near = float(orbit.excess(inside))
            lz = model.angular_momentum(y0)
            difference = float(model.energy(y0) - analysis.effective_potential(model, inside, lz))
            assert abs(near - difference) <= 1e-13 * scale, (case.name, side, near, difference)


LIFTING_OFF = {
    "case 5": (sj.cases.special_case(5).model, sj.cases.special_case(5).y0),
    "case 5, inwards first (lifts off after the pericentre)": (
        sj.cases.special_case(5).model,
        sj.cases.special_case(5).y0.at[1].set(-0.5),
    ),
    "marble on surface 6, slow (down the convex wall)": (
        sj.RollingSphere(SIX, k=0.5, g=1.0, rolling="marble"),
        jnp.array([0.5, 0.0, 0.0, 0.05, 0.0]),
    ),
}


@pytest.mark.parametrize("name", LIFTING_OFF)
def test_liftoff_predicted_by_quadrature_matches_integration(name):
    model, y0 = LIFTING_OFF[name]
    rho, t = analysis.liftoff(model, y0)
    assert analysis.classify(model, y0) == Motion.LIFTS_OFF
    traj = sj.simulate(model, y0, 2 * float(t), num_points=2, rtol=1e-13, atol=1e-15)
    assert traj.status == Status.LIFTOFF
    np.testing.assert_allclose(traj.t_end, t, rtol=1e-8)
    np.testing.assert_allclose(traj.y_end[0], rho, rtol=1e-8)
    np.testing.assert_allclose(model.normal_force(traj.y_end), 0.0, atol=1e-9)


def test_no_liftoff_where_the_normal_force_stays_positive():
    for case in (1, 4):
        preset = sj.cases.special_case(case)
        rho, t = analysis.liftoff(preset.model, preset.y0)
        assert np.isnan(rho) and t == np.inf
    # already lifting off at the start: t = 0
    five = sj.cases.special_case(5)
    fast = five.y0.at[1].set(5.0)
    assert float(five.model.normal_force(fast)) < 0
    assert tuple(float(x) for x in analysis.liftoff(five.model, fast)) == (1.0, 0.0)


def test_circular_phidot_balances_gravity():
    model = sj.cases.special_case(3).model
    phidot = analysis.circular_phidot(model, 2.5)
    field = model.vector_field(0.0, jnp.array([2.5, 0.0, 0.0, phidot]))
    np.testing.assert_allclose(field[1], 0.0, atol=1e-15)
    assert np.isnan(analysis.circular_phidot(model, 1.5))  # f' < 0 inside the valley floor


def test_surface_6_separatrix_separates_falling_from_bound_in_integration():
    model = sj.cases.special_case(6).model
    fall, escape = analysis.critical_phidot(model, 0.5, 0.0)
    assert 0.2260024 < float(fall) < 0.2260029 and 0.5 < float(escape) < 1.5
    below = jnp.array([0.5, 0.0, 1.0, float(fall) * (1 - 1e-6)])
    above = jnp.array([0.5, 0.0, 1.0, float(fall) * (1 + 1e-6)])
    assert analysis.classify(model, below) == Motion.FALLS
    assert analysis.classify(model, above) == Motion.BOUND
    assert sj.simulate(model, below, 300.0, num_points=3).status == Status.SINGULAR
    bound = sj.simulate(model, above, 300.0, num_points=3001)
    assert bound.status == Status.SUCCESS
    rho_min, rho_max = analysis.turning_points(model, above)
    assert float(rho_min) <= float(jnp.min(bound.rho)) * (1 + 1e-9)
    assert float(jnp.max(bound.rho)) <= float(rho_max) * (1 + 1e-9)
    # The paper's cases 6 and 7 (0.22600245 and 0.22600244) both lie below: both fall.
    for case in (6, 7):
        assert analysis.classify(model, sj.cases.special_case(case).y0) == Motion.FALLS


def _escape_at_infinity(model, rho0):
    """phidot0 with E = V_eff(inf) = m g f(inf) from (rho0, 0): the closed form of the escape
    separatrix where the barrier is the limit at infinity (the rubber ball)."""
    far, _ = model.surface.height_at_infinity()
    depth = float(far) - float(model.surface.height(rho0))
    return np.sqrt(2 * float(model.g) * depth / ((1 + float(model.k)) * rho0**2))


def test_escape_separatrix_is_the_limit_at_infinity_on_slowly_decaying_wells():
    # Surface 6 (n = -1/3) and n = -0.1: the old grid to 1e12 rho0 stopped 4e-5 rad/s short.
    for n in (-1 / 3, -0.1):
        model = sj.RollingSphere(sj.PowerSurface(-0.1, 0.08, n), k=0.5, g=1.0)
        fall, escape, error = analysis.separatrices(model, 0.5, 0.0)
        np.testing.assert_allclose(escape, _escape_at_infinity(model, 0.5), rtol=1e-10)
        assert float(error) == 0.0
    # The same profile as a FunctionSurface: extrapolated, within its stated uncertainty.
    profile = sj.FunctionSurface(lambda r, p: -0.1 * (r - 0.08) ** p, -1 / 3)
    extrapolated = analysis.separatrices(sj.RollingSphere(profile, k=0.5, g=1.0), 0.5, 0.0)
    exact = _escape_at_infinity(sj.cases.special_case(6).model, 0.5)
    assert abs(float(extrapolated.phidot_escape) - exact) <= max(
        float(extrapolated.escape_uncertainty), 1e-12
    )
    assert float(extrapolated.escape_uncertainty) < 1e-10
    declared = sj.FunctionSurface(lambda r, p: -0.1 * (r - 0.08) ** p, -1 / 3, at_infinity=0.0)
    declared_model = sj.RollingSphere(declared, k=0.5, g=1.0)
    np.testing.assert_allclose(analysis.critical_phidot(declared_model, 0.5)[1], exact, rtol=1e-10)


def test_an_estimated_limit_at_infinity_is_reported():
    # 1/log rho converges slower than any power: extrapolated, with an honest uncertainty
    fn = lambda r, p: -p / jnp.log(r + 2.0)  # noqa: E731
    model = sj.RollingSphere(sj.FunctionSurface(fn, 1.0), k=0.4)
    with pytest.warns(UserWarning, match="extrapolated height at infinity"):
        _, escape = analysis.critical_phidot(model, 1.0)
    uncertainty = analysis.separatrices(model, 1.0).escape_uncertainty
    exact = sj.RollingSphere(sj.FunctionSurface(fn, 1.0, at_infinity=0.0), k=0.4)
    truth = _escape_at_infinity(exact, 1.0)
    assert abs(float(escape) - truth) <= float(uncertainty) < 0.2 * truth
    # a bowl that flattens to rounding by 1e12: the settled height, not an infinity
    saturating = sj.FunctionSurface(lambda r, p: p * r**2 / (1 + 0.75 * r**2), 0.5)
    np.testing.assert_allclose(saturating.height_at_infinity()[0], 0.5 / 0.75, rtol=1e-14)
    growing = sj.FunctionSurface(lambda r, p: p * jnp.log(r), 1.0)
    assert float(growing.height_at_infinity()[0]) == np.inf
    assert float(sj.PowerSumSurface([1.0, -2.0], [0.0, 2.0]).height_at_infinity()[0]) == -np.inf
    assert float(sj.PowerSumSurface([1.0, -2.0], [0.0, -2.0]).height_at_infinity()[0]) == 1.0


def test_escape_separatrix_against_integration():
    model = sj.cases.special_case(6).model
    _, escape = analysis.critical_phidot(model, 0.5, 0.0)
    for offset in (1e-9, 1e-2):  # 1e-9 below, rho_max ~ 1e25 lies beyond the grid (1e12 rho0)
        slower = jnp.array([0.5, 0.0, 0.0, float(escape) * (1 - offset)])
        faster = jnp.array([0.5, 0.0, 0.0, float(escape) * (1 + offset)])
        assert analysis.classify(model, slower) == Motion.BOUND
        assert analysis.classify(model, faster) == Motion.ESCAPES
        _, rho_max = analysis.turning_points(model, slower)
        assert 1e4 < float(rho_max) < np.inf and (offset > 1e-3 or float(rho_max) > 1e20)
    # 1e-2 below: E = V_eff(rho_max) at rho_max = (0.1 / |E|)^3 ~ 1e4
    lz = model.angular_momentum(slower)
    np.testing.assert_allclose(
        analysis.effective_potential(model, rho_max, lz), model.energy(slower), rtol=1e-10
    )
    # Integration: 1e-2 below, the orbit is at rho_max (rhodot = 0) half a radial period later
    # (the quadrature's, 5.3e6 s) and never beyond it; 1e-2 above, it is still on its way out.
    period = float(analysis.radial_period(model, slower))
    times = jnp.array([0.25, 0.5, 0.75]) * period
    bound = sj.simulate(model, slower, period, ts=times, **TIGHT)
    np.testing.assert_allclose(bound.rho[1], rho_max, rtol=1e-7)
    assert abs(float(bound.rhodot[1])) < 1e-4 * float(jnp.max(jnp.abs(bound.rhodot)))
    assert float(jnp.max(bound.rho)) <= float(rho_max) * (1 + 1e-9)
    free = sj.simulate(model, faster, period, ts=times, **TIGHT)
    assert free.status == Status.SUCCESS
    assert float(free.rho[2]) > 2 * float(rho_max) and bool(jnp.all(free.rhodot > 0))


def test_separatrices_do_not_exist_where_they_cannot():
    cone = sj.cases.special_case(1).model
    fall, escape = analysis.critical_phidot(cone, 1.0, 0.0)
    assert np.isnan(fall) and np.isnan(escape)  # the axis is guarded; z grows without bound
    well = sj.cases.elliptic_orbit(5).model  # z = -GM/(g rho): no falling in with L_z != 0
    fall, escape = analysis.critical_phidot(well, 100.0, 0.0)
    assert np.isnan(fall)
    gm = 12.0  # escape where the Newtonian energy reaches 0: phidot = sqrt(2 GM / rho^3)
    np.testing.assert_allclose(escape, np.sqrt(2 * gm / 100.0**3), rtol=1e-9)


def test_effective_potential_criterion_is_the_slope_squared():
    model = sj.cases.elliptic_orbit(5).model
    np.testing.assert_allclose(
        analysis.effective_potential_criterion(model, 100.0), (1.2 / 100.0**2) ** 2, rtol=1e-14
    )


def test_analysis_refuses_dissipative_models_and_invalid_states():
    drag = sj.cases.special_case(1, friction=True)
    with pytest.raises(ValueError, match="frictionless model"):
        analysis.turning_points(drag.model, drag.y0)
    with pytest.raises(ValueError, match="frictionless model"):
        analysis.critical_phidot(drag.model, 1.0)
    six = sj.cases.special_case(6)
    inside = jnp.array([0.05, 0.0, 0.0, 0.2])  # rho below surface 6's inner edge
    with pytest.raises(ValueError, match="inside the surface.s domain"):
        analysis.classify(six.model, inside)  # concrete: refused before anything compiles
    # Traced, it cannot raise (equinox's run-time checks are off, as in the command's process):
    # every result is nan, and classify's code is -1.
    traced = eqx.filter_jit(lambda y: analysis.turning_points(six.model, y))
    assert np.isnan(np.asarray(traced(inside))).all()
    code = eqx.filter_jit(lambda y: analysis.classify(six.model, y))(inside)
    assert int(code) == orbits.INVALID_MOTION == -1


def test_the_compiled_analysis_holds_no_host_callback():
    """A concrete y0 is checked before the analysis compiles, so that its compiled functions hold
    no host callback (JAX's persistent cache keeps none that do); under the caller's jit the
    check is part of the computation: an invalid y0 gives NaN, with no callback either."""
    six = sj.cases.special_case(6)
    y0 = jnp.asarray(six.y0)
    compiled = (
        (orbits._turning_points, (six.model, y0)),
        (orbits.motion_code, (six.model, y0)),
        (orbits._checked_quadratures, (six.model, y0)),
        (orbits._separatrices, (six.model, y0[0], y0[1])),
    )
    for function, args in compiled:
        assert "callback" not in function.lower(*args).as_text()
    under_jit = jax.jit(lambda y: analysis.turning_points(six.model, y))
    assert "callback" not in under_jit.lower(y0).as_text()
    assert np.all(np.isnan(under_jit(y0.at[0].set(-1.0))))  # rho < 0: not a state
    assert np.array_equal(under_jit(y0), analysis.turning_points(six.model, six.y0), equal_nan=True)

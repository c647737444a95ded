"""Orbit analysis against accurate simulation (apocentre events), closed forms, separatrices."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import spherejax as sj
from spherejax import Status, analysis
from spherejax.analysis import Motion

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


def test_escape_separatrix_against_integration():
    model = sj.cases.special_case(6).model
    _, escape = analysis.critical_phidot(model, 0.5, 0.0)
    slower = jnp.array([0.5, 0.0, 0.0, float(escape) * (1 - 1e-3)])
    faster = jnp.array([0.5, 0.0, 0.0, float(escape) * (1 + 1e-3)])
    assert analysis.classify(model, slower) == Motion.BOUND
    assert analysis.classify(model, faster) == Motion.ESCAPES
    _, rho_max = analysis.turning_points(model, slower)
    traj = sj.simulate(model, slower, 2000.0, num_points=4001)
    assert float(jnp.nanmax(traj.rho)) <= float(rho_max) * (1 + 1e-9)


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
    with pytest.raises(eqx.EquinoxRuntimeError, match="inside the surface.s domain"):
        analysis.classify(six.model, jnp.array([0.05, 0.0, 0.0, 0.2]))

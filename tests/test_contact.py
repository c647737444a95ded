"""Contact forces against Newton in space and the paper's eq. (61); lift-off, slip, resistance."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import SURFACES, closed_form_contact, scipy_event_time

import spherejax as sj
from spherejax import Status

STATES = ((0.7, -0.4, 1.2, 0.9), (1.5, 0.8, -0.3, -0.6), (0.35, 0.1, 2.0, 2.0))


@pytest.mark.parametrize("surface", SURFACES)
@pytest.mark.parametrize("coeffs", [(), (0.05, 0.02, 0.01)])
def test_contact_forces_match_newton_and_eq_61(surface, coeffs):
    a, h, n = surface
    drag = sj.PowerSeriesDrag(coeffs) if coeffs else None
    model = sj.RollingSphere(sj.PowerSurface(a, h, n), k=0.4, g=1.3, m=2.0, drag=drag)
    for offset, rhodot, phi, phidot in STATES:
        y = np.array([h + offset, rhodot, phi, phidot])
        normal, paper, friction = closed_form_contact(y, a, h, n, 0.4, 1.3, 2.0, coeffs)
        state = jnp.asarray(y)
        np.testing.assert_allclose(model.normal_force(state), normal, rtol=1e-12)
        np.testing.assert_allclose(model.normal_force_paper(state), paper, rtol=1e-11)
        np.testing.assert_allclose(model.friction_force(state), friction, rtol=1e-11)
        # The identity behind eq. (61): the paper's multiplier exceeds N by k m a.n.
        a_normal = normal / 2.0 - 1.3 * model.unit_normal(state)[2]
        np.testing.assert_allclose(paper - normal, 0.4 * 2.0 * a_normal, rtol=1e-9, atol=1e-12)


def test_normal_force_is_finite_at_a_valley_floor_where_eq_61_is_0_over_0():
    model = sj.cases.special_case(3, friction=True).model
    y = jnp.array([2.0, 0.3, 0.0, 0.4])  # f'(2) = 0 on surface 3
    # At f' = 0: a.n = f'' rhodot^2, n_z = 1.
    np.testing.assert_allclose(model.normal_force(y), 2.0 * 0.09 + 1.0, rtol=1e-14)
    np.testing.assert_allclose(model.normal_force_paper(y), 1.01 * 0.18 + 1.0, rtol=1e-14)


def test_case_3_with_drag_settles_to_mg():
    case = sj.cases.special_case(3, friction=True)
    traj = sj.simulate(case.model, case.y0, case.t1, num_points=701)
    assert traj.status == Status.SUCCESS
    normal = np.asarray(traj.normal_force)
    assert np.all(normal > 0)
    np.testing.assert_allclose(normal[-1], 1.0, atol=1e-6)  # m g with m = g = 1
    np.testing.assert_allclose(traj.rho[-1], 2.0, atol=1e-3)


def test_fig_31_lifts_off_at_t0_without_integrating():
    case = sj.cases.special_case(3, friction=True)
    y0 = case.y0.at[3].set(3.0)
    assert float(case.model.normal_force(y0)) < 0
    traj = sj.simulate(case.model, y0, case.t1, num_points=11)
    assert traj.status == Status.LIFTOFF and float(traj.t_end) == 0.0
    assert int(traj.num_steps) == 0 and "normal force" in traj.message
    np.testing.assert_array_equal(traj.ys[0], y0)
    assert np.all(np.isnan(traj.ys[1:]))


def test_mid_flight_liftoff_is_the_root_of_n():
    # Case 5 as printed escapes; moving out fast over the well's convex rim it leaves the surface.
    case = sj.cases.special_case(5)
    traj = sj.simulate(case.model, case.y0, case.t1, rtol=1e-12, atol=1e-14)
    assert traj.status == Status.LIFTOFF
    np.testing.assert_allclose(traj.model.normal_force(traj.y_end), 0.0, atol=1e-9)
    params = (-1.0, 0.0, -1.0, 0.0, 1.0)
    root = scipy_event_time(case.y0, 10.0, lambda t, y: closed_form_contact(y, *params)[0], *params)
    np.testing.assert_allclose(traj.t_end, root, rtol=1e-9)
    assert 0 < float(traj.t_end) < 1


def test_slip_stops_where_friction_reaches_mu_n():
    case = sj.cases.special_case(1)
    free = sj.simulate(case.model, case.y0, 10.0, num_points=4001)
    ratio = np.asarray(free.friction_force / free.normal_force)
    mu = 0.5 * (ratio.min() + ratio.max())
    model = sj.RollingSphere(case.model.surface, k=0.4, g=1.0, mu_static=mu)
    traj = sj.simulate(model, case.y0, 10.0, num_points=4001, rtol=1e-12, atol=1e-14)
    assert traj.status == Status.SLIP and "mu_static" in traj.message
    first = np.argmax(ratio > mu) if ratio[0] <= mu else 0
    t = np.asarray(free.t)
    # The crossing by linear interpolation of the densely sampled ratio brackets the root.
    assert t[first - 1] <= float(traj.t_end) <= t[first]
    y = traj.y_end
    np.testing.assert_allclose(model.friction_force(y), mu * model.normal_force(y), rtol=1e-9)
    # Starting already beyond mu_static: SLIP at t0.
    tight = sj.RollingSphere(case.model.surface, k=0.4, g=1.0, mu_static=0.5 * ratio[0])
    at_start = sj.simulate(tight, case.y0, 10.0, num_points=4001, rtol=1e-12, atol=1e-14)
    assert at_start.status == Status.SLIP and float(at_start.t_end) == 0.0


def test_rolling_resistance_dissipates_mu_n_v():
    model = sj.RollingSphere(
        sj.PowerSurface(1.0, 2.0, 2.0),
        k=0.4,
        drag=sj.PowerSeriesDrag((0.02, 0.01)),
        rolling_resistance=0.05,
        resistance_speed=1e-3,
    )
    y = jnp.array([1.3, 0.5, 0.1, 0.5])
    power = jax.jvp(model.energy, (y,), (model.vector_field(0.0, y),))[1]
    speed = float(model.speed(y))
    normal = float(model.normal_force(y))
    expected = -(0.02 * speed**2 + 0.01 * speed**3) - 0.05 * normal * speed**2 / np.hypot(
        speed, 1e-3
    )
    np.testing.assert_allclose(power, expected, rtol=1e-12)


def test_rolling_resistance_brings_the_sphere_to_rest_in_the_valley():
    model = sj.RollingSphere(sj.PowerSurface(1.0, 2.0, 2.0), k=0.4, rolling_resistance=0.05)
    traj = sj.simulate(model, jnp.array([1.3, 0.5, 0.1, 0.5]), 200.0, num_points=2001)
    assert traj.status == Status.SUCCESS
    energy = np.asarray(traj.energy)
    assert np.all(np.diff(energy) <= 1e-12)
    assert float(traj.speed[-1]) < 2e-3 and abs(float(traj.rho[-1]) - 2.0) < 1e-2

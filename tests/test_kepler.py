"""The gravity-well toolkit: eq. (41) against the paper's orbits, elements, Kepler's third law."""

import jax.numpy as jnp
import numpy as np
import pytest

import spherejax as sj
from spherejax import analysis, kepler
from spherejax._models.cases import elliptic_orbit, elliptic_orbit_constants


@pytest.mark.parametrize("orbit", [2, 3, 5, 6])
def test_phidot_for_periapsis_reproduces_the_papers_orbits(orbit):
    c = elliptic_orbit_constants(orbit)
    gm = c["G"] * c["M"]
    y0 = np.asarray(elliptic_orbit(orbit).y0)
    periapsis = c["l"] * np.sqrt(gm / c["g"])  # eq. (40)
    phidot = float(kepler.phidot_for_periapsis(gm, y0[0], y0[1], periapsis))
    printed = abs(y0[3])
    digits = 6  # every printed phidot0 has six significant digits
    assert f"{phidot:.{digits - 1}e}" == f"{printed:.{digits - 1}e}", (phidot, printed)


def test_periapsis_start_is_undetermined_and_bound_range_matches_fig_20():
    assert np.isnan(kepler.phidot_for_periapsis(1.0, 70.0, 0.0, 70.0))
    # Fig. 20: orbit 5 (GM = 12, g = 10, l = 50, rho0 = 100) is bound for |rhodot0| < 0.329464.
    limit = kepler.rhodot_bound_limit(12.0, 100.0, 50 * np.sqrt(12 / 10))
    assert f"{float(limit):.6f}" == "0.329464"
    # Just inside the limit eq. (41) still has a solution, and its Newtonian energy is negative.
    phidot = kepler.phidot_for_periapsis(12.0, 100.0, 0.999 * limit, 50 * np.sqrt(1.2))
    elements = kepler.orbital_elements(12.0, jnp.array([100.0, 0.999 * limit, 0.0, phidot]))
    assert elements.energy < 0
    np.testing.assert_allclose(elements.periapsis, 50 * np.sqrt(1.2), rtol=1e-12)


def test_orbital_elements_of_known_orbits():
    gm, r = 3.0, 7.0
    circle = kepler.orbital_elements(gm, jnp.array([r, 0.0, 0.0, np.sqrt(gm / r**3)]))
    np.testing.assert_allclose(circle.semi_major_axis, r, rtol=1e-14)
    np.testing.assert_allclose(circle.eccentricity, 0.0, atol=1e-7)
    np.testing.assert_allclose(circle.period, 2 * np.pi * np.sqrt(r**3 / gm), rtol=1e-14)
    target = kepler.KeplerOrbit(semi_major_axis=10.0, eccentricity=0.6, GM=gm, periapsis_angle=0.3)
    elements = kepler.orbital_elements(gm, target.periapsis_state())
    np.testing.assert_allclose(elements.semi_major_axis, 10.0, rtol=1e-13)
    np.testing.assert_allclose(elements.eccentricity, 0.6, rtol=1e-13)
    np.testing.assert_allclose(elements.apoapsis, target.apoapsis, rtol=1e-13)
    np.testing.assert_allclose(target.radius(0.3), target.periapsis, rtol=1e-15)
    np.testing.assert_allclose(target.radius(0.3 + np.pi), target.apoapsis, rtol=1e-15)
    escape = kepler.orbital_elements(gm, jnp.array([r, 0.0, 0.0, 1.01 * np.sqrt(2 * gm / r**3)]))
    assert escape.energy > 0 and np.isinf(escape.apoapsis) and np.isnan(escape.period)


def test_kepler_orbit_validation():
    with pytest.raises(ValueError, match="eccentricity"):
        kepler.KeplerOrbit(1.0, 1.2, 1.0)
    with pytest.raises(ValueError, match="semi_major_axis > 0"):
        kepler.KeplerOrbit(-1.0, 0.2, 1.0)


@pytest.mark.parametrize("k", [0.0, 0.4])
def test_keplers_third_law_in_the_far_field(k):
    gm, g = 2.0, 1.0
    surface = kepler.kepler_surface(gm, g, k)
    np.testing.assert_allclose(surface.a, -(1 + k) * gm / g, rtol=1e-15)
    model = sj.RollingSphere(surface, k=k, g=g)
    scale = np.sqrt((1 + k) * gm / g)
    for distance, tolerance in ((1e3, 1e-9), (1e2, 1e-6)):
        target = kepler.KeplerOrbit(distance * scale, 0.3, gm)
        y0 = target.periapsis_state()
        assert kepler.kepler_criterion(gm, g, target.periapsis, k) < 1.5 / distance
        period = analysis.radial_period(model, y0)
        np.testing.assert_allclose(period, target.period, rtol=tolerance)
        assert abs(float(analysis.apsidal_angle(model, y0)) - 2 * np.pi) < 10 * tolerance
    # The precession does not depend on the sense of motion.
    mirrored = y0.at[3].multiply(-1)
    np.testing.assert_allclose(
        kepler.keplerian_deviation(model, mirrored, gm), kepler.keplerian_deviation(model, y0, gm)
    )
    # Near the centre the well is not Keplerian: at 3 scale lengths the deviation is large.
    near = kepler.KeplerOrbit(3 * scale, 0.3, gm).periapsis_state()
    precession, period_error = kepler.keplerian_deviation(model, near, gm)
    assert precession > 1e-3 and abs(period_error) > 1e-3


def test_deviation_shrinks_with_l_on_surface_5():
    # The paper's surface 5 (GM = g = 1, k = 0), orbits of eccentricity 0.3 with periapsis l.
    table = kepler.well_deviation([3.0, 10.0, 30.0, 100.0], 0.3, measure=True)
    precession, period_error = np.abs(table["precession"]), np.abs(table["period_error"])
    assert np.all(np.diff(precession) < 0) and np.all(np.diff(period_error) < 0)
    # Both scale as f'^2 ~ l^-4: a decade in l is four decades in the deviation.
    slope = np.polyfit(np.log(table["l"][1:]), np.log(precession[1:]), 1)[0]
    assert -4.3 < slope < -3.7, slope
    # Integration agrees where the deviation is well above its own accuracy (l <= 30).
    np.testing.assert_allclose(table["measured_precession"][:3], table["precession"][:3], rtol=1e-3)
    np.testing.assert_allclose(
        table["measured_period_error"][:3], table["period_error"][:3], rtol=1e-3
    )

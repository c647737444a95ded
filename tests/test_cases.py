"""The paper's presets: values from docs/paper.md, and the elliptic orbits' own consistency."""

import numpy as np
import pytest

import spherejax as sj
from spherejax import Status
from spherejax._models.cases import elliptic_orbit, elliptic_orbit_constants, special_case


def test_special_case_values():
    case = special_case(4)
    np.testing.assert_array_equal(case.y0, [0.6, 0.7, 1.0, 0.5])
    assert (float(case.model.surface.a), float(case.model.surface.h)) == (0.2, 1.8)
    assert float(case.model.g) == 0.7 and float(case.model.k) == 0.1 and case.t1 == 700.0
    one_a = special_case("1a", friction=True)
    np.testing.assert_array_equal(one_a.y0, [1.0, 0.0, 0.0, 3.0])
    np.testing.assert_array_equal(one_a.model.drag.coeffs, [0.01, 0.01])
    assert one_a.t1 == 250.0
    five = special_case(5, friction=True)
    np.testing.assert_array_equal(
        five.model.drag.coeffs, [0.001, 0.001, 0.002, 0.002, 0.003, 0.003]
    )
    assert special_case(1).model.drag is None
    assert special_case(7).y0[3] == 0.22600244 and special_case(6).y0[3] == 0.22600245


def test_unknown_cases_raise():
    with pytest.raises(ValueError, match="one of 1, 1a, 2"):
        special_case(8)
    with pytest.raises(ValueError, match="drag coefficients for cases"):
        special_case(7, friction=True)
    with pytest.raises(ValueError, match="1-6"):
        elliptic_orbit(7)


def _kepler_periapsis(gm, y0):
    """Periapsis of the Newtonian orbit through y0 (eqs. 35-39), per unit mass."""
    rho, rhodot, _, phidot = np.asarray(y0)
    energy = 0.5 * (rhodot**2 + rho**2 * phidot**2) - gm / rho
    h = rho**2 * phidot
    return gm / (-2 * energy) * (1 - np.sqrt(1 + 2 * energy * h**2 / gm**2))


@pytest.mark.parametrize("orbit", [2, 3, 5, 6])
def test_elliptic_orbits_satisfy_eq_41(orbit):
    # Eq. (41): the periapsis of the Kepler orbit through y0 is l sqrt(GM/g), to the printed digits.
    c = elliptic_orbit_constants(orbit)
    gm = c["G"] * c["M"]
    expected = c["l"] * np.sqrt(gm / c["g"])
    np.testing.assert_allclose(_kepler_periapsis(gm, elliptic_orbit(orbit).y0), expected, rtol=2e-5)


def test_elliptic_orbits_use_the_gravity_well():
    case = elliptic_orbit(3)
    c = elliptic_orbit_constants(3)
    np.testing.assert_allclose(case.model.surface.a, -c["G"] * c["M"] / c["g"], rtol=1e-15)
    assert float(case.model.surface.n) == -1.0 and float(case.model.k) == 0.0
    assert case.y0[2] == pytest.approx(-np.pi / 4)  # phi0 (printed before rhodot0 in the paper)
    for orbit in (1, 4):  # start at the periapsis itself
        y0 = elliptic_orbit(orbit).y0
        assert y0[1] == 0 and y0[0] == elliptic_orbit_constants(orbit)["l"]


@pytest.mark.parametrize("orbit", [1, 2, 3, 4, 5, 6])
def test_every_elliptic_orbit_runs_bound_and_conserves_energy(orbit):
    case = elliptic_orbit(orbit)
    traj = sj.simulate(case.model, case.y0, case.t1, num_points=501)
    assert traj.status == Status.SUCCESS
    energy = np.asarray(traj.energy)
    assert energy[0] < 0 and np.max(np.abs(energy / energy[0] - 1)) < 1e-7
    assert np.all(np.isfinite(traj.rho)) and float(np.max(traj.rho)) < 50 * float(case.y0[0])

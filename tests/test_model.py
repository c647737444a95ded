"""RollingSphere: energies and angular momentum against closed forms, and input validation."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import SURFACES, closed_form_energy

import spherejax as sj
from spherejax import Status


@pytest.mark.parametrize("a, h, n", SURFACES)
def test_energies_match_eqs_9_to_12(a, h, n):
    model = sj.RollingSphere(sj.PowerSurface(a, h, n), k=0.3, g=9.81, m=2.0)
    y = jnp.array([h + 0.7, -0.4, 1.2, 0.9])
    np.testing.assert_allclose(
        model.energy(y), closed_form_energy(np.asarray(y), a, h, n, 0.3, 9.81, m=2.0), rtol=1e-14
    )
    np.testing.assert_allclose(model.potential_energy(y), 2.0 * 9.81 * a * 0.7**n, rtol=1e-14)
    np.testing.assert_allclose(model.angular_momentum(y), 2.0 * (h + 0.7) ** 2 * 0.9, rtol=1e-15)
    slope = a * n * 0.7 ** (n - 1)
    speed = np.sqrt((1 + slope**2) * 0.4**2 + (h + 0.7) ** 2 * 0.9**2)
    np.testing.assert_allclose(model.speed(y), speed, rtol=1e-14)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"m": 0.0}, "m=0.0 is not allowed; m must be > 0"),
        ({"g": -1.0}, "g must be >= 0"),
        ({"k": -1.0}, "k must be > -1"),
        ({"k": np.nan}, "k must be"),
        ({"drag": sj.PowerSeriesDrag((0.1, -0.2))}, "drag coefficient.*>= 0"),
        ({"surface": sj.PowerSurface(np.inf, 0.0, 1.0)}, "surface parameter.*finite"),
        ({"surface": "cone"}, "AbstractSurface"),
    ],
)
def test_invalid_parameters_raise(kwargs, match):
    arguments = {"surface": sj.PowerSurface(), **kwargs}
    with pytest.raises(ValueError, match=match):
        sj.RollingSphere(**arguments)


def test_unphysical_inertia_warns():
    with pytest.warns(UserWarning, match="outside the physical range"):
        sj.RollingSphere(sj.PowerSurface(), k=0.9)


def test_drag_needs_a_1d_sequence():
    with pytest.raises(ValueError, match="1-D sequence"):
        sj.PowerSeriesDrag([[0.1, 0.2]])


def test_status_values_are_fixed():
    expected = dict(
        SUCCESS=0,
        LIFTOFF=1,
        SLIP=2,
        SINGULAR=3,
        MAX_STEPS=4,
        NONFINITE=5,
        EVENT=6,
        INVALID_INPUT=7,
        EVENT_NOT_LOCATED=8,
        BALL_DOES_NOT_FIT=9,
        MAX_EVENTS=10,
    )
    assert {s.name: int(s) for s in Status} == expected
    assert all(s.message for s in Status)


def test_natural_scales_make_the_far_orbit_as_accurate_as_the_near_one():
    # Elliptic orbit 3 (rho ~ 1e12 m) and orbit 5 (rho ~ 100 m) at the default tolerances.
    drifts = []
    for orbit in (3, 5):
        case = sj.cases.elliptic_orbit(orbit)
        traj = sj.simulate(case.model, case.y0, case.t1, num_points=201)
        energy = np.asarray(traj.energy)
        drifts.append(np.max(np.abs(energy / energy[0] - 1)))
    assert max(drifts) < 1e-7, drifts

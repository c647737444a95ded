"""The autodiff equations of motion against the paper's closed forms, and the generic mechanics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import SURFACES, closed_form_vector_field
from hypothesis import given, settings
from hypothesis import strategies as st

import spherejax as sj
from spherejax._models.mechanics import euler_lagrange_accelerations


@jax.jit
def _autodiff_field(params, y):
    a, h, n, k, g, m = params
    model = sj.RollingSphere(sj.PowerSurface(a, h, n), k=k, g=g, m=m)
    return model.vector_field(0.0, y)


@jax.jit
def _autodiff_field_drag(params, coeffs, y):
    a, h, n, k, g, m = params
    model = sj.RollingSphere(
        sj.PowerSurface(a, h, n), k=k, g=g, m=m, drag=sj.PowerSeriesDrag(coeffs)
    )
    return model.vector_field(0.0, y)


def _state(surface_index, offset, rhodot, phi, phidot):
    a, h, n = SURFACES[surface_index]
    fractional = n != round(n)
    rho = h + offset if (fractional or n < 0) else 0.2 + 2.5 * offset
    return np.array([rho, rhodot, phi, phidot])


def _assert_close(actual, expected):
    expected = np.asarray(expected)
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(np.asarray(actual), expected, rtol=1e-12, atol=1e-12 * scale)


surface_index = st.integers(0, len(SURFACES) - 1)
offsets = st.floats(0.05, 3.0)
rates = st.floats(-3.0, 3.0)
scale_a = st.floats(0.2, 5.0)
inertia = st.floats(0.0, 2 / 3)
gravity = st.floats(0.1, 10.0)
mass = st.floats(0.1, 10.0)


@settings(max_examples=60, deadline=None)
@given(surface_index, offsets, rates, rates, rates, scale_a, inertia, gravity, mass)
def test_frictionless_accelerations_match_eqs_21_22(i, off, rhodot, phi, phidot, sa, k, g, m):
    a, h, n = SURFACES[i]
    y = _state(i, off, rhodot, phi, phidot)
    expected = closed_form_vector_field(y, a * sa, h, n, k, g, m)
    actual = _autodiff_field(jnp.array([a * sa, h, n, k, g, m]), jnp.asarray(y))
    _assert_close(actual, expected)


@settings(max_examples=60, deadline=None)
@given(
    surface_index,
    offsets,
    rates,
    rates,
    rates,
    inertia,
    gravity,
    mass,
    st.lists(st.floats(0.0, 0.1), min_size=6, max_size=6),
)
def test_drag_accelerations_match_eqs_50_51(i, off, rhodot, phi, phidot, k, g, m, coeffs):
    a, h, n = SURFACES[i]
    y = _state(i, off, rhodot, phi, phidot)
    expected = closed_form_vector_field(y, a, h, n, k, g, m, coeffs=coeffs)
    params = jnp.array([a, h, n, k, g, m])
    actual = _autodiff_field_drag(params, jnp.asarray(coeffs), jnp.asarray(y))
    _assert_close(actual, expected)


def test_drag_at_rest_is_finite_with_finite_gradient():
    model = sj.RollingSphere(sj.PowerSurface(1.0, 0.0, 2.0), drag=sj.PowerSeriesDrag((0.1, 0.2)))
    y = jnp.array([1.0, 0.0, 0.0, 0.0])
    field = model.vector_field(0.0, y)
    jacobian = jax.jacfwd(lambda s: model.vector_field(0.0, s))(y)
    assert np.all(np.isfinite(field)) and np.all(np.isfinite(jacobian))
    # At rest only gravity acts: rhoddot = -g f' / ((1 + k)(1 + f'^2)) with f' = 2.
    np.testing.assert_allclose(field[1], -2.0 / (1.4 * 5.0), rtol=1e-14)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_generic_mechanics_linear_system(dim):
    # L = qdot.M.qdot/2 - q.K.q/2 with constant SPD M, K: qddot = -M^{-1} K q (+ M^{-1} Q).
    rng = np.random.default_rng(dim)
    basis = rng.normal(size=(dim, dim))
    mass = basis @ basis.T + dim * np.eye(dim)
    stiffness = np.diag(rng.uniform(1, 2, size=dim))
    force = rng.normal(size=dim)
    q, qdot = rng.normal(size=dim), rng.normal(size=dim)

    def lagrangian(q, qdot):
        return 0.5 * qdot @ mass @ qdot - 0.5 * q @ stiffness @ q

    actual = euler_lagrange_accelerations(lagrangian, jnp.asarray(q), jnp.asarray(qdot), force)
    expected = np.linalg.solve(mass, -stiffness @ q + force)
    np.testing.assert_allclose(actual, expected, rtol=1e-12)


def test_generic_mechanics_velocity_dependent_mass():
    # A particle in polar coordinates: rddot = r thetadot^2, thetaddot = -2 rdot thetadot / r.
    def lagrangian(q, qdot):
        return 0.5 * (qdot[0] ** 2 + q[0] ** 2 * qdot[1] ** 2)

    q, qdot = jnp.array([2.0, 0.3]), jnp.array([0.5, 1.5])
    actual = euler_lagrange_accelerations(lagrangian, q, qdot)
    np.testing.assert_allclose(actual, [2.0 * 1.5**2, -2 * 0.5 * 1.5 / 2.0], rtol=1e-14)

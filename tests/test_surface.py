"""Surfaces: the guarded power, autodiff slopes and curvatures, domains, and the other profiles."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import SURFACES
from hypothesis import given, settings
from hypothesis import strategies as st

import spherejax as sj
from spherejax import guarded_power


@settings(max_examples=80, deadline=None)
@given(st.floats(1e-3, 1e3), st.floats(-4.0, 4.0))
def test_guarded_power_positive_base_and_gradients(x, n):
    value, (dx, dn) = jax.value_and_grad(guarded_power, argnums=(0, 1))(x, n)
    np.testing.assert_allclose(value, x**n, rtol=1e-13)
    np.testing.assert_allclose(dx, n * x ** (n - 1), rtol=1e-12, atol=1e-300)
    np.testing.assert_allclose(dn, np.log(x) * x**n, rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("n", [-3.0, -2.0, -1.0, 1.0, 2.0, 3.0])
def test_guarded_power_negative_base_integer_exponent(n):
    x = -1.7
    value, dx = jax.value_and_grad(guarded_power)(x, n)
    np.testing.assert_allclose(value, np.power(x, n), rtol=1e-14)
    np.testing.assert_allclose(dx, n * np.power(x, n - 1), rtol=1e-13)


def test_guarded_power_undefined_is_nan_with_finite_gradients():
    value, grads = jax.value_and_grad(guarded_power, argnums=(0, 1))(-0.5, 0.5)
    assert np.isnan(value)
    assert np.all(np.isfinite(grads))
    assert guarded_power(0.0, 2.0) == 0.0 and guarded_power(0.0, 0.0) == 1.0
    assert guarded_power(0.0, -1.0) == np.inf
    grads_at_zero = jax.grad(guarded_power, argnums=(0, 1))(0.0, 0.5)
    assert np.all(np.isfinite(grads_at_zero))


@pytest.mark.parametrize("a, h, n", SURFACES)
def test_power_surface_slope_and_curvature(a, h, n):
    surface = sj.PowerSurface(a, h, n)
    for rho in (h + 0.3, h + 1.1, h + 2.5):
        x = rho - h
        np.testing.assert_allclose(surface.height(rho), a * x**n, rtol=1e-14)
        np.testing.assert_allclose(surface.slope(rho), a * n * x ** (n - 1), rtol=1e-13)
        np.testing.assert_allclose(
            surface.curvature(rho), a * n * (n - 1) * x ** (n - 2), rtol=1e-12, atol=1e-14
        )


def test_power_surface_gradients_in_parameters_are_finite_everywhere_defined():
    def height(params, rho):
        return sj.PowerSurface(*params).height(rho)

    for params, rho in (
        ((0.2, 1.8, 3.0), 0.6),
        ((-0.1, 0.08, -1 / 3), 0.5),
        ((1.0, 0.0, 0.5), 1.0),
    ):
        grads = jax.grad(height)(jnp.array(params), rho)
        assert np.all(np.isfinite(grads)), (params, grads)
    # d/dh of a (rho - h)^n = -a n (rho - h)^(n-1) on surface 4, below h (negative base).
    grads = jax.grad(height)(jnp.array([0.2, 1.8, 3.0]), 0.6)
    np.testing.assert_allclose(grads[1], -0.2 * 3 * (0.6 - 1.8) ** 2, rtol=1e-13)


@pytest.mark.parametrize(
    "params, rho, inside",
    [
        ((1.0, 0.0, 0.5), 0.5, True),
        ((1.0, 0.0, 0.5), 0.0, False),
        ((-0.1, 0.08, -1 / 3), 0.07, False),
        ((-0.1, 0.08, -1 / 3), 0.09, True),
        ((-1.0, 0.0, -1.0), 0.0, False),
        ((0.2, 1.8, 3.0), 0.6, True),
        ((1.0, 2.0, 2.0), 2.0, True),
    ],
)
def test_power_surface_domain(params, rho, inside):
    surface = sj.PowerSurface(*params)
    assert bool(surface.in_domain(rho)) is inside
    a, h, n = params
    if rho < h and n != round(n):
        assert np.isnan(surface.height(rho))


def test_power_sum_surface_is_the_sum_of_its_terms():
    surface = sj.PowerSumSurface(a=[-1.0, 0.3], n=[-1.0, 2.0], h=0.1)
    rho = 1.7
    np.testing.assert_allclose(surface.height(rho), -1 / 1.6 + 0.3 * 1.6**2, rtol=1e-14)
    np.testing.assert_allclose(surface.slope(rho), 1 / 1.6**2 + 0.6 * 1.6, rtol=1e-14)
    assert not bool(surface.in_domain(0.1))
    with pytest.raises(ValueError, match="equal-length"):
        sj.PowerSumSurface(a=[1.0, 2.0], n=[1.0])


def test_function_surface_with_parameters_and_domain():
    surface = sj.FunctionSurface(
        lambda rho, p: p["depth"] * jnp.log(rho), {"depth": 0.5}, domain=lambda rho, p: rho < 10
    )
    np.testing.assert_allclose(surface.slope(2.0), 0.25, rtol=1e-15)
    np.testing.assert_allclose(surface.curvature(2.0), -0.125, rtol=1e-15)
    assert bool(surface.in_domain(2.0)) and not bool(surface.in_domain(11.0))
    assert not bool(surface.in_domain(-1.0))
    grad = jax.grad(lambda s: s.height(3.0))(surface)
    np.testing.assert_allclose(grad.params["depth"], np.log(3.0), rtol=1e-15)
    with pytest.raises(ValueError, match="callable"):
        sj.FunctionSurface(3.0)


def test_derivatives_at_a_zero_base_are_exact():
    valley = sj.PowerSurface(1.0, 2.0, 2.0)  # z = (rho - 2)^2: slope 0, curvature 2 at rho = 2
    assert float(valley.slope(2.0)) == 0.0 and float(valley.curvature(2.0)) == 2.0
    cubic = sj.PowerSurface(0.2, 1.8, 3.0)
    assert float(cubic.curvature(1.8)) == 0.0
    assert float(jax.grad(jax.grad(jax.grad(guarded_power)))(0.0, 3.0)) == 6.0
    cone = sj.PowerSurface(1.0, 0.0, 1.0)
    assert float(cone.slope(0.0)) == 1.0
    # d/dn x^n -> 0 as x -> 0 for n > 0; derivatives in a, h, n at the floor are finite.
    grads = jax.grad(lambda p: sj.PowerSurface(*p).height(2.0))(jnp.array([1.0, 2.0, 2.0]))
    np.testing.assert_array_equal(grads, [0.0, 0.0, 0.0])


def test_a_bad_parameter_is_named():
    with pytest.raises(ValueError, match=r"PowerSurface: a='one' must be a number"):
        sj.PowerSurface(a="one")
    with pytest.raises(ValueError, match=r"PowerSumSurface: n=\['x'\] must be a number"):
        sj.PowerSumSurface(a=[1.0], n=["x"])


def test_a_function_surface_says_what_its_function_must_take():
    with pytest.raises(ValueError, match=r"fn must take \(rho, params\).*TypeError"):
        sj.FunctionSurface(lambda rho: -1 / rho)
    with pytest.raises(ValueError, match="must return a scalar height"):
        sj.FunctionSurface(lambda rho, p: jnp.stack([rho, rho]))

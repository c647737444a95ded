"""The tensor-product B-spline of `GridSurface` against FITPACK and against exact polynomials."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.interpolate import RectBivariateSpline, make_interp_spline

from spherejax._surfaces.bspline import TensorSpline, axis_degree


def _derivative(function, dx, dy):
    for _ in range(dx):
        function = jax.grad(function, 0)
    for _ in range(dy):
        function = jax.grad(function, 1)
    return jax.vmap(function)


@functools.partial(jax.jit, static_argnames=("orders", "degree"))
def _spline_derivatives(x, y, z, u, v, orders, degree):
    """Each derivative (dx, dy) in `orders` of the spline of degree `degree`, at (u, v)."""
    spline = TensorSpline(x, y, z, degree)
    return [_derivative(spline, dx, dy)(u, v) for dx, dy in orders]


def _random_grid(rng, nx, ny):
    x = np.sort(rng.uniform(-1.0, 1.0, nx))
    y = np.sort(rng.uniform(-2.0, 1.0, ny))
    return x, y, rng.normal(size=(nx, ny))


@pytest.mark.parametrize("shape", [(9, 12), (6, 5)])
def test_values_and_derivatives_match_fitpacks_interpolating_spline(shape):
    """FITPACK's s = 0 spline (RectBivariateSpline) of the same degrees on an uneven grid: every
    derivative of order up to 3 (each below its axis's degree, as FITPACK evaluates) to 1e-12,
    at random points, the grid's corners and its points."""
    rng = np.random.default_rng(0)
    x, y, z = _random_grid(rng, *shape)
    degree_y = axis_degree(shape[1], 5)
    assert (axis_degree(shape[0], 5), degree_y) == (5, 5 if shape[1] > 5 else 3)
    reference = RectBivariateSpline(x, y, z, kx=5, ky=degree_y, s=0)
    u, v = rng.uniform(x[0], x[-1], 60), rng.uniform(y[0], y[-1], 60)
    u[:2], v[:2] = x[[0, -1]], y[[-1, 0]]
    orders = tuple((dx, dy) for dx in range(4) for dy in range(min(4 - dx, degree_y)))
    ours = _spline_derivatives(x, y, z, u, v, orders, 5)
    for (dx, dy), values in zip(orders, ours, strict=True):
        expected = reference.ev(u, v, dx=dx, dy=dy)
        scale = np.max(np.abs(expected))
        np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-13 * scale)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    (at_points,) = _spline_derivatives(x, y, z, xx.ravel(), yy.ravel(), ((0, 0),), 5)
    np.testing.assert_allclose(at_points, z.ravel(), rtol=0, atol=1e-13)


@pytest.mark.parametrize("degree", [3, 5, 7])
def test_a_polynomial_of_the_splines_degree_is_reproduced(degree):
    """A tensor spline of degree k reproduces x^a y^b for a, b <= k exactly (closed form)."""
    rng = np.random.default_rng(degree)
    x, y, _ = _random_grid(rng, degree + 4, degree + 3)
    powers = rng.integers(0, degree + 1, size=(3, 2))
    weights = rng.normal(size=3)

    def polynomial(u, v):
        return sum(w * u**a * v**b for w, (a, b) in zip(weights, powers, strict=True))

    z = polynomial(*np.meshgrid(x, y, indexing="ij"))
    u, v = rng.uniform(x[0], x[-1], 40), rng.uniform(y[0], y[-1], 40)
    orders = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (2, 1), (0, 3))
    ours = _spline_derivatives(x, y, z, u, v, orders, degree)
    for (dx, dy), values in zip(orders, ours, strict=True):
        exact = _derivative(polynomial, dx, dy)(jnp.asarray(u), jnp.asarray(v))
        np.testing.assert_allclose(values, exact, rtol=1e-10, atol=1e-10)


def test_each_axis_is_scipys_not_a_knot_spline_and_off_the_grid_is_nan():
    """Along one axis the spline is scipy's `make_interp_spline` (not-a-knot) of degree 7; the
    derivative in the heights is the spline of the direction (it is linear in them)."""
    rng = np.random.default_rng(3)
    x, y, z = _random_grid(rng, 11, 9)
    row, u = 4, rng.uniform(x[0], x[-1], 30)
    (ours,) = _spline_derivatives(x, y, z, u, np.full_like(u, y[row]), ((0, 0),), 7)
    np.testing.assert_allclose(ours, make_interp_spline(x, z[:, row], k=7)(u), rtol=1e-11)
    outside = np.array([x[0] - 1e-9, x[0], x[-1] + 1e-9])
    (off,) = _spline_derivatives(x, y, z, outside, y[[0, -1]][[0, 1, 1]] + [0, 1e-9, 0],
                                 ((0, 0),), 7)  # fmt: skip
    assert np.isnan(np.asarray(off)).all()

    @jax.jit
    def at_point(heights):
        return TensorSpline(jnp.asarray(x), jnp.asarray(y), heights, 7)(0.1, -0.5)

    direction = jnp.asarray(rng.normal(size=z.shape))
    _, tangent = jax.jvp(at_point, (jnp.asarray(z),), (direction,))
    np.testing.assert_allclose(tangent, at_point(direction), rtol=1e-12)


def test_a_short_axis_takes_the_largest_odd_degree_it_allows():
    assert [axis_degree(size, 5) for size in (4, 5, 6, 7, 40)] == [3, 3, 5, 5, 5]
    assert [axis_degree(size, 7) for size in (6, 8, 9)] == [5, 7, 7]

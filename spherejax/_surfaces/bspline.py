"""Interpolating tensor-product B-splines of odd degree on a rectilinear grid, in JAX.

Along an axis of N points the spline of degree k (odd, k < N) has not-a-knot ends: its knots are
the grid's points less the (k + 1)/2 nearest each end, with each end repeated k + 1 times
(de Boor, *A Practical Guide to Splines*, ch. XIII; scipy's `make_interp_spline` places them the
same way). It is a polynomial of degree k between knots, k - 1 times continuously
differentiable, and it reproduces any polynomial of degree k exactly. Its coefficients solve the
collocation equations at the grid's points, so they are a linear, differentiable function of the
heights. (interpax, which the ecosystem offers, has cubic splines only.)

The spline is kept as one polynomial per grid cell, in powers of the cell's own coordinates
s, t in [0, 1]: the Cox-de Boor recursion run on polynomials in s instead of numbers gives each
B-spline's piece exactly, once. A point then costs two interval searches, one gather of its
cell's (k + 1)^2 coefficients and their product with the powers of s and t, which autodiff
differentiates cheaply in either mode. (Measured, a Hessian under vmap: the recursion at every
point, or the cell's polynomial built from the B-spline coefficients around it, cost 2.6 times
more; Horner's rule 4 times more in reverse mode.)
"""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp

from .._core.types import Array, Float, Scalar


def knots(points: Float[Array, " N"], degree: int) -> Float[Array, " N+k+1"]:
    """The not-a-knot knot vector of an odd `degree` over `points` (N > degree of them)."""
    half = (degree + 1) // 2
    inner = points[half : points.shape[0] - half]
    return jnp.concatenate(
        [jnp.repeat(points[:1], degree + 1), inner, jnp.repeat(points[-1:], degree + 1)]
    )


def cell_pieces(points: Float[Array, " N"], degree: int) -> tuple[Array, Array]:
    """For each cell [p_c, p_c+1]: the index of the first of the k + 1 B-splines nonzero on it,
    and their pieces, (k + 1 splines, k + 1 powers of s = (u - p_c) / (p_c+1 - p_c))."""
    knot_vector = knots(points, degree)
    left_ends, widths = points[:-1], jnp.diff(points)
    spans = jnp.searchsorted(knot_vector, left_ends, side="right") - 1

    def pieces(span, origin, width):
        local = jax.lax.dynamic_slice(knot_vector, (span - degree + 1,), (2 * degree,))
        values = jnp.zeros((1, degree + 1), dtype=points.dtype).at[0, 0].set(1.0)
        for level in range(1, degree + 1):
            right = local[degree : degree + level, None] - origin  # (t_right - u) = right - w s
            left = origin - local[degree - level : degree, None]  # (u - t_left) = left + w s
            ratio = values / (right + left)
            times_s = width * jnp.pad(ratio[:, :-1], ((0, 0), (1, 0)))
            values = jnp.pad(right * ratio - times_s, ((0, 1), (0, 0)))
            values += jnp.pad(left * ratio + times_s, ((1, 0), (0, 0)))
        return values

    return spans - degree, jax.vmap(pieces)(spans, left_ends, widths)


def collocation(first: Array, pieces: Array) -> Array:
    """The matrix of every B-spline at every grid point (each cell's left end, and the last
    point at s = 1): coefficients c solve A c = heights."""
    size = first.shape[0] + 1
    at_points = jnp.concatenate([pieces[:, :, 0], jnp.sum(pieces[-1:], axis=2)])
    starts = jnp.concatenate([first, first[-1:]])

    def row(start, values):
        return jax.lax.dynamic_update_slice(jnp.zeros(size, values.dtype), values, (start,))

    return jax.vmap(row)(starts, at_points)


def axis_degree(size: int, degree: int) -> int:
    """The odd degree an axis of `size` points carries: `degree`, or less on a short axis."""
    return min(degree, size - 1 if size % 2 == 0 else size - 2)


def edge_margin(axis_x: Array, axis_y: Array, u: Scalar, v: Scalar) -> Scalar:
    """The distance from (u, v) to the nearest edge of the grid over the two axes' points
    (negative outside)."""
    return jnp.min(jnp.stack([u - axis_x[0], axis_x[-1] - u, v - axis_y[0], axis_y[-1] - v]))


def _cell(points: Array, u: Scalar) -> tuple[Array, Scalar]:
    cell = jnp.clip(jnp.searchsorted(points, u, side="right") - 1, 0, points.shape[0] - 2)
    return cell, (u - points[cell]) / (points[cell + 1] - points[cell])


def _powers(s: Scalar, degree: int) -> Array:
    """(1, s, s^2, ..., s^degree), by products (so every derivative is finite at s = 0)."""
    powers = [jnp.ones_like(s)]
    for _ in range(degree):
        powers.append(powers[-1] * s)
    return jnp.stack(powers)


@functools.partial(jax.jit, static_argnames="degree")
def _cell_polynomials(x: Array, y: Array, z: Array, degree: int) -> Array:
    """Each cell's polynomial, (Nx - 1, Ny - 1, kx + 1 powers of s, ky + 1 of t): compiled once
    a shape, since a surface is also built outside any solve (a figure, a notebook)."""
    first_x, pieces_x = cell_pieces(x, axis_degree(x.shape[0], degree))
    first_y, pieces_y = cell_pieces(y, axis_degree(y.shape[0], degree))
    along_x = jnp.linalg.solve(collocation(first_x, pieces_x), z)
    coefficients = jnp.linalg.solve(collocation(first_y, pieces_y), along_x.T).T
    rows_x = first_x[:, None] + jnp.arange(pieces_x.shape[1])
    rows_y = first_y[:, None] + jnp.arange(pieces_y.shape[1])
    in_x = jnp.einsum("cra,crn->can", pieces_x, coefficients[rows_x])
    return jnp.einsum("cadq,dqb->cdab", in_x[:, :, rows_y], pieces_y)


class TensorSpline(eqx.Module):
    """The interpolating tensor-product spline of heights z[i, j] at (x[i], y[j]).

    Each axis has degree `degree` where it has more than `degree` points, and otherwise the
    largest odd degree its points allow (3 for 4 or 5 points). NaN off the grid. It keeps each
    cell's polynomial: (kx + 1)(ky + 1) numbers a cell, 64 at degree 7.
    """

    x: Float[Array, " Nx"]
    y: Float[Array, " Ny"]
    cells: Float[Array, "Nx-1 Ny-1 kx+1 ky+1"]

    def __init__(self, x: Array, y: Array, z: Array, degree: int):
        self.x, self.y = x, y
        self.cells = _cell_polynomials(x, y, z, degree)

    def __call__(self, u: Scalar, v: Scalar) -> Scalar:
        (i, s), (j, t) = _cell(self.x, u), _cell(self.y, v)
        cell = self.cells[i, j]
        value = _powers(s, cell.shape[0] - 1) @ cell @ _powers(t, cell.shape[1] - 1)
        return jnp.where(edge_margin(self.x, self.y, u, v) >= 0, value, jnp.nan)

"""GridSurface: a measured height map on a rectilinear grid, as a C2 bicubic spline.

The interpolant is interpax's "cubic2" (a natural-derivative C2 cubic spline along each axis):
its value error falls as the fourth power of the grid spacing and its curvature as the second,
and it is a differentiable function of the heights, so a height map can be fitted to observed
trajectories (path "surface.z"). Outside the grid the surface is off its domain: a solve stops
at the edge with SINGULAR, never with an extrapolated answer.
"""

import interpax
import jax.numpy as jnp
import numpy as np

from .._core.checks import concrete_values
from .._core.types import Array, ArrayLike, Bool, Float, Scalar
from .height_field import AbstractHeightField

METHOD = "cubic2"


def _axis(values: ArrayLike, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.ndim != 1 or array.size < 4:
        raise ValueError(f"GridSurface: {name} must be a 1-D array of at least 4 grid points.")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"GridSurface: {name} holds NaN or infinite values.")
    if np.any(np.diff(array) <= 0):
        raise ValueError(f"GridSurface: {name} must be strictly increasing.")
    return array


class GridSurface(AbstractHeightField):
    """A height map z[i, j] at (x[i], y[j]) (`numpy.meshgrid(x, y, indexing="ij")`).

    **Arguments:** `x` (Nx,), `y` (Ny,), strictly increasing, at least 4 points each; `z`
    (Nx, Ny), finite. The grid's coordinates are fixed; the heights are a differentiable
    parameter ("surface.z").
    """

    x: Float[Array, " Nx"]
    y: Float[Array, " Ny"]
    z: Float[Array, "Nx Ny"]

    def __init__(self, x: ArrayLike, y: ArrayLike, z: ArrayLike):
        x, y = _axis(x, "x"), _axis(y, "y")
        z = jnp.asarray(z, dtype=float)
        if tuple(z.shape) != (x.size, y.size):
            raise ValueError(
                f"GridSurface: z must have shape (len(x), len(y)) = ({x.size}, {y.size}) "
                f"(z[i, j] at (x[i], y[j])), got {tuple(z.shape)}."
            )
        heights = concrete_values(z)
        if heights is not None and not np.all(np.isfinite(heights)):
            raise ValueError("GridSurface: z holds NaN or infinite heights.")
        self.x, self.y, self.z = jnp.asarray(x), jnp.asarray(y), jnp.asarray(z, dtype=float)

    def spline(self) -> interpax.Interpolator2D:
        """The C2 interpolant of the heights (its coefficients are a function of z)."""
        return interpax.Interpolator2D(self.x, self.y, self.z, method=METHOD, extrap=False)

    def parameter_units(self) -> dict[str, str]:
        return {"z": "m"}

    def height(self, x: Scalar, y: Scalar) -> Scalar:
        return _evaluate(self.spline(), x, y)

    def in_domain(self, x: Scalar, y: Scalar) -> Bool[Array, ""]:
        return self.domain_margin(x, y) >= 0

    def domain_margin(self, x: Scalar, y: Scalar) -> Scalar:
        """The distance to the grid's nearest edge (negative outside)."""
        return jnp.min(jnp.stack([x - self.x[0], self.x[-1] - x, y - self.y[0], self.y[-1] - y]))

    def prepared(self) -> "PreparedGrid":
        return PreparedGrid(self)


def _evaluate(spline: interpax.Interpolator2D, x: Scalar, y: Scalar) -> Scalar:
    return spline(jnp.reshape(x, (1,)), jnp.reshape(y, (1,)))[0]


class PreparedGrid(AbstractHeightField):
    """A `GridSurface` with its spline coefficients computed once, for the steps of a solve."""

    grid: GridSurface
    interpolant: interpax.Interpolator2D

    def __init__(self, grid: GridSurface):
        self.grid, self.interpolant = grid, grid.spline()

    def height(self, x: Scalar, y: Scalar) -> Scalar:
        return _evaluate(self.interpolant, x, y)

    def in_domain(self, x: Scalar, y: Scalar) -> Bool[Array, ""]:
        return self.grid.in_domain(x, y)

    def domain_margin(self, x: Scalar, y: Scalar) -> Scalar:
        return self.grid.domain_margin(x, y)

    def prepared(self) -> "PreparedGrid":
        return self

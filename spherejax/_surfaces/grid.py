"""GridSurface: a measured height map on a rectilinear grid, as a tensor spline of degree 7.

The interpolant is the not-a-knot tensor-product B-spline of degree 7 (`bspline.py`), six times
continuously differentiable; an axis of fewer than 8 points takes degree 5, and one of 4 or 5
points degree 3. Its value error falls as the eighth power of the grid spacing and its
curvature's as the sixth, and it is a differentiable function of the heights, so a height map
can be fitted to observed trajectories (path "surface.z"). Its seventh derivatives jump at the
knots, high enough an order that the solver's steps stay as long as on a smooth surface
(docs/models.md, "How smooth a height map must be"). It keeps 64 numbers a grid cell (512 bytes:
about 0.5 GB for a 1000 x 1000 map). Outside the grid the surface is off its domain: a solve
stops at the edge with SINGULAR, never with an extrapolated answer.
"""

import jax.numpy as jnp
import numpy as np

from .._core.checks import concrete_values
from .._core.types import Array, ArrayLike, Bool, Float, Scalar
from .bspline import TensorSpline, edge_margin
from .height_field import AbstractHeightField

DEGREE = 7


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
    parameter ("surface.z"). The surface is their interpolating spline of degree 7 (less along
    an axis of fewer than 8 points).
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

    def spline(self) -> TensorSpline:
        """The spline of the heights (its coefficients are a linear function of z)."""
        return TensorSpline(self.x, self.y, self.z, DEGREE)

    def parameter_units(self) -> dict[str, str]:
        return {"z": "m"}

    def height(self, x: Scalar, y: Scalar) -> Scalar:
        return self.spline()(x, y)

    def in_domain(self, x: Scalar, y: Scalar) -> Bool[Array, ""]:
        return self.domain_margin(x, y) >= 0

    def domain_margin(self, x: Scalar, y: Scalar) -> Scalar:
        """The distance to the grid's nearest edge (negative outside)."""
        return edge_margin(self.x, self.y, x, y)

    def prepared(self) -> "PreparedGrid":
        return PreparedGrid(self)


class PreparedGrid(AbstractHeightField):
    """A `GridSurface` with its spline coefficients computed once, for the steps of a solve."""

    grid: GridSurface
    interpolant: TensorSpline

    def __init__(self, grid: GridSurface):
        self.grid, self.interpolant = grid, grid.spline()

    def height(self, x: Scalar, y: Scalar) -> Scalar:
        return self.interpolant(x, y)

    def in_domain(self, x: Scalar, y: Scalar) -> Bool[Array, ""]:
        return self.grid.in_domain(x, y)

    def domain_margin(self, x: Scalar, y: Scalar) -> Scalar:
        return self.grid.domain_margin(x, y)

    def prepared(self) -> "PreparedGrid":
        return self

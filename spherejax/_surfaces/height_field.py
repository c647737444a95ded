"""Surfaces z = f(x, y): any JAX function, a paraboloid or saddle, and a surface of revolution.

Each gives its height and its domain; the gradient and Hessian come from autodiff. Heights off
the domain are NaN, `in_domain` says where that is, and `domain_margin` is a smooth function
that is positive inside and crosses zero at the edge, where a solve stops with SINGULAR.
A measured height map is `GridSurface` (`grid.py`).
"""

import abc
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp

from .._core.types import Array, ArrayLike, Bool, Float, Scalar
from .profiles import AbstractSurface, _as_float_array


class AbstractHeightField(eqx.Module):
    """A surface z = f(x, y) over the horizontal plane."""

    @abc.abstractmethod
    def height(self, x: Scalar, y: Scalar) -> Scalar:
        """The height f(x, y) at a point."""

    @abc.abstractmethod
    def in_domain(self, x: Scalar, y: Scalar) -> Bool[Array, ""]:
        """Whether the surface is defined, with a finite gradient, at a point."""

    @abc.abstractmethod
    def domain_margin(self, x: Scalar, y: Scalar) -> Scalar:
        """Positive inside the domain, zero at its edge; 1 where there is no edge."""

    @abc.abstractmethod
    def prepared(self) -> "AbstractHeightField":
        """The same surface with what every evaluation reuses computed once (itself for most)."""

    def parameter_units(self) -> dict[str, str]:
        """The unit of each scalar parameter by its path in the surface ("a": "1/m"); a
        parameter not named (a `HeightField`'s own) has no unit the surface knows."""
        return {}

    def gradient(self, x: Scalar, y: Scalar) -> Float[Array, "2"]:
        """(f_x, f_y), by autodiff."""
        return jax.grad(lambda p: self.height(p[0], p[1]))(jnp.stack([x, y]))

    def hessian(self, x: Scalar, y: Scalar) -> Float[Array, "2 2"]:
        """The matrix of second derivatives, by autodiff."""
        return jax.hessian(lambda p: self.height(p[0], p[1]))(jnp.stack([x, y]))


def _finite_where_defined(surface: AbstractHeightField, x: Scalar, y: Scalar) -> Bool[Array, ""]:
    return jnp.isfinite(surface.height(x, y)) & jnp.all(jnp.isfinite(surface.gradient(x, y)))


class HeightField(AbstractHeightField):
    """A surface from any JAX function `fn(x, y, params) -> z`, with differentiable `params`.

    **Arguments:** `fn`, a pure function of the point and a pytree of parameters; `params`, that
    pytree (its array leaves are what sweeps and fits vary, by the path "surface.params");
    `domain`, an optional function `domain(x, y, params) -> margin`, positive inside the domain
    and zero at its edge (a disc of radius R: R**2 - x**2 - y**2). Without it the surface is
    defined wherever f and its gradient are finite.
    """

    fn: Callable[[Scalar, Scalar, Any], Scalar] = eqx.field(static=True)
    params: Any
    domain: Callable[[Scalar, Scalar, Any], Scalar] | None = eqx.field(static=True)

    def __init__(self, fn: Callable, params: Any = (), domain: Callable | None = None):
        if not callable(fn) or (domain is not None and not callable(domain)):
            raise ValueError(
                "HeightField needs a callable fn(x, y, params) -> z and, optionally, a callable "
                "domain(x, y, params) -> margin."
            )
        self.fn, self.domain = fn, domain
        self.params = jax.tree.map(lambda v: _as_float_array(v, "params", "HeightField"), params)
        one = jnp.asarray(1.0)
        for name, function in (("fn", fn), ("domain", domain)):
            if function is None:
                continue
            try:
                shape = jax.eval_shape(function, one, one, self.params).shape
            except Exception as error:  # the user's function, called as the surface will call it
                raise ValueError(
                    f"HeightField: {name} must take (x, y, params) and return a scalar; calling "
                    f"{name}(x, y, params) raised {type(error).__name__}: {error}"
                ) from None
            if shape != ():
                raise ValueError(
                    f"HeightField: {name}(x, y, params) must return a scalar, got shape {shape}."
                )

    def height(self, x: Scalar, y: Scalar) -> Scalar:
        return self.fn(x, y, self.params)

    def in_domain(self, x: Scalar, y: Scalar) -> Bool[Array, ""]:
        finite = _finite_where_defined(self, x, y)
        return finite if self.domain is None else finite & (self.domain_margin(x, y) >= 0)

    def domain_margin(self, x: Scalar, y: Scalar) -> Scalar:
        if self.domain is None:
            return jnp.asarray(1.0)
        return jnp.asarray(self.domain(x, y, self.params), dtype=float)

    def prepared(self) -> "HeightField":
        return self


class Paraboloid(AbstractHeightField):
    """z = (a x**2 + b y**2) / 2: an elliptic paraboloid, a saddle when a b < 0, a plane at 0.

    **Arguments:** `a`, `b`, the curvatures along x and y at the origin (units 1/m).
    """

    a: Float[Array, "*batch"]
    b: Float[Array, "*batch"]

    def __init__(self, a: ArrayLike = 1.0, b: ArrayLike = 1.0):
        self.a = _as_float_array(a, "a", "Paraboloid")
        self.b = _as_float_array(b, "b", "Paraboloid")

    def parameter_units(self) -> dict[str, str]:
        return {"a": "1/m", "b": "1/m"}

    def height(self, x: Scalar, y: Scalar) -> Scalar:
        return 0.5 * (self.a * x**2 + self.b * y**2)

    def in_domain(self, x: Scalar, y: Scalar) -> Bool[Array, ""]:
        return jnp.isfinite(x) & jnp.isfinite(y)

    def domain_margin(self, x: Scalar, y: Scalar) -> Scalar:
        return jnp.asarray(1.0)

    def prepared(self) -> "Paraboloid":
        return self


AXIS_RADIUS = 1e-8
"""`Revolution` evaluates the profile at sqrt(x^2 + y^2 + AXIS_RADIUS^2), a smooth function of
(x, y) whose Hessian is finite on the axis (that of f(sqrt(x^2 + y^2)) is 0/0 there). The slope
changes by a relative AXIS_RADIUS^2 / (2 rho^2): 5e-17 at rho = 1."""


class Revolution(AbstractHeightField):
    """A surface of revolution z = profile(sqrt(x**2 + y**2)), from any `AbstractSurface`.

    **Arguments:** `profile`, e.g. `PowerSurface(a, h, n)`; its parameters are reached by paths
    such as "surface.profile.a". A cone's apex is rounded over `AXIS_RADIUS`.
    """

    profile: AbstractSurface

    def __init__(self, profile: AbstractSurface):
        if not isinstance(profile, AbstractSurface):
            raise ValueError(
                "Revolution needs a profile such as sj.PowerSurface(a, h, n), got "
                f"{type(profile).__name__}."
            )
        self.profile = profile

    def parameter_units(self) -> dict[str, str]:
        return {f"profile.{path}": unit for path, unit in self.profile.parameter_units().items()}

    def height(self, x: Scalar, y: Scalar) -> Scalar:
        return self.profile.height(jnp.sqrt(x**2 + y**2 + AXIS_RADIUS**2))

    def in_domain(self, x: Scalar, y: Scalar) -> Bool[Array, ""]:
        rho = jnp.sqrt(x**2 + y**2 + AXIS_RADIUS**2)
        return self.profile.in_domain(rho) & _finite_where_defined(self, x, y)

    def domain_margin(self, x: Scalar, y: Scalar) -> Scalar:
        return self.profile.domain_margin(jnp.sqrt(x**2 + y**2 + AXIS_RADIUS**2))

    def prepared(self) -> "Revolution":
        return self

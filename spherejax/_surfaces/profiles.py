"""Axisymmetric surfaces z = f(rho): the paper's power law (eq. 3), sums of powers, user profiles.

Each surface gives its height and its domain; slope and curvature come from autodiff. Heights off
the surface's domain are NaN, and `in_domain` says where that is.
"""

import abc
from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp

from .._core.types import Array, ArrayLike, Bool, Float, Scalar


def _as_float_array(value: ArrayLike, name: str = "a parameter", owner: str = "a surface") -> Array:
    """`value` as a float array, or a ValueError naming the parameter and its owner."""
    try:
        return jnp.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{owner}: {name}={value!r} must be a number or an array of numbers."
        ) from None


@jax.custom_jvp
def guarded_power(x: ArrayLike, n: ArrayLike) -> Array:
    """`x**n` for real `n`, with finite values and exact derivatives wherever it is defined.

    Defined for x > 0 with any n, x < 0 with integer n, and x = 0 with n >= 0 (the value at 0 for
    n < 0 is inf). Elsewhere (x < 0 with fractional n) the value is NaN with zero derivatives.
    `log` only ever sees positive arguments (the double-`where` trick), and a custom derivative
    rule, d/dx x**n = n x**(n-1) (a guarded power again) and d/dn x**n = log|x| x**n; at x = 0
    it applies n x**(n-1) exactly, so derivatives of every order are right there too (the floor
    of z = (rho - 2)**2 has curvature 2, the apex of a cone slope 1). An infinite derivative
    (at x = 0 for n < 1, off the domain) is reported as 0.

    **Arguments:** `x`, the base; `n`, the exponent (both broadcast).

    **Returns:** the guarded power, elementwise.
    """
    x = jnp.asarray(x)
    n = jnp.asarray(n)
    nonzero = x != 0
    magnitude = jnp.exp(n * _log_abs_nonzero(x))
    is_integer = n == jnp.round(n)
    odd = is_integer & (jnp.mod(jnp.round(n), 2) == 1)
    signed = jnp.where((x < 0) & odd, -magnitude, magnitude)
    at_zero = jnp.where(n > 0, 0.0, jnp.where(n == 0, 1.0, jnp.inf))
    value = jnp.where(nonzero, signed, at_zero)
    return jnp.where((x < 0) & ~is_integer, jnp.nan, value)


@guarded_power.defjvp
def _guarded_power_jvp(primals, tangents):
    x, n = primals
    dx, dn = tangents
    value = guarded_power(x, n)
    # Off the domain (NaN) and at a singular zero base (inf) both derivatives are 0.
    safe_value = jnp.where(jnp.isfinite(value), value, 0.0)
    nonzero = x != 0
    # n x^(n-1) is itself a guarded power away from 0 (never n x^n / x: for n = 1 its derivative
    # 1/x - x/x^2 is rounding error of size eps/x, a curvature of 0.1 at the apex of a cone); at
    # 0 it is n [n == 1], and so on by _zero_base_power's own rule for every higher order. Both
    # branches are finite, so they are blended arithmetically (a jnp.where here fails to lower
    # under vmap of a second derivative).
    away = jnp.asarray(nonzero, dtype=value.dtype)
    lower = guarded_power(jnp.where(nonzero, x, 1.0), n - 1)
    lower = jnp.where(jnp.isfinite(value), lower, 0.0)
    d_dx = away * n * lower + (1 - away) * n * _zero_base_power(x, n - 1)
    d_dn = safe_value * _log_abs_nonzero(x)  # 0 at x = 0, where log|x| is replaced by 0
    return value, d_dx * dx + d_dn * dn


def _log_abs_nonzero(x: Array) -> Array:
    """log|x| for x != 0, and 0 at x = 0 (log of a safe 1, never of 0)."""
    return jnp.log(jnp.abs(jnp.where(x != 0, x, 1.0)))


@jax.custom_jvp
def _zero_base_power(x: Array, n: Array) -> Array:
    """The finite value of x**n at x = 0, that is [n == 0] (0 in place of inf for n < 0)."""
    return jnp.where(n == 0, jnp.ones_like(x), jnp.zeros_like(x))


@_zero_base_power.defjvp
def _zero_base_power_jvp(primals, tangents):
    x, n = primals
    dx, _ = tangents
    return _zero_base_power(x, n), n * _zero_base_power(x, n - 1) * dx


def power_domain(rho: ArrayLike, h: ArrayLike, n: ArrayLike) -> Bool[Array, "..."]:
    """Where (rho - h)**n is finite: rho > h for fractional n, rho != h for integer n < 0."""
    x = jnp.asarray(rho) - h
    is_integer = n == jnp.round(n)
    return jnp.where(is_integer, (n >= 0) | (x != 0), x > 0)


class AbstractSurface(eqx.Module):
    """An axisymmetric surface z = f(rho): a height, its domain and the domain's edge."""

    @abc.abstractmethod
    def height(self, rho: Scalar) -> Scalar:
        """The height f(rho) at a scalar radius."""

    @abc.abstractmethod
    def in_domain(self, rho: Scalar) -> Bool[Array, ""]:
        """Whether the surface is defined, with a finite slope, at a scalar radius."""

    @abc.abstractmethod
    def inner_edge(self) -> Scalar:
        """The smallest radius the sphere can reach: the axis (0) unless the surface ends before.

        Orbit analysis treats reaching it as falling in.
        """

    @abc.abstractmethod
    def domain_margin(self, rho: Scalar) -> Scalar:
        """A smooth function that is positive inside the domain and crosses zero at its edge.

        The simulator stops with SINGULAR where it reaches zero; 1 where the surface knows no
        edge (a solve that leaves the domain regardless is stopped by the vector field's NaN).
        """

    def height_at_infinity(self, scale: Scalar = 1.0) -> tuple[Scalar, Scalar]:
        """(lim f(rho) as rho -> inf, its uncertainty): +-inf where f grows without bound.

        This default extrapolates from radii 1e6 to 1e12 `scale` (`extrapolated_limit`); the
        power surfaces know the limit exactly (uncertainty 0), and a `FunctionSurface` can be
        told it.
        """
        return extrapolated_limit(self.height, scale)

    def parameter_units(self) -> dict[str, str]:
        """The unit of each scalar parameter by its path in the surface ("a": "m^(1-n)");
        a parameter not named has no unit the surface knows."""
        return {}

    def slope(self, rho: Scalar) -> Scalar:
        """f'(rho), by autodiff."""
        return jax.grad(self.height)(rho)

    def curvature(self, rho: Scalar) -> Scalar:
        """f''(rho), by autodiff."""
        return jax.grad(self.slope)(rho)


def extrapolated_limit(height: Callable[[Scalar], Scalar], scale: Scalar) -> tuple[Scalar, Scalar]:
    """(lim height(rho) as rho -> inf, an error estimate), by Aitken's delta-squared on the
    radii 1e6, 1e7, ..., 1e12 scale.

    On a geometric sequence of radii, f = f_inf + c rho^p (p < 0) gives heights whose
    differences shrink by a constant ratio r, and Aitken's step sums that tail exactly; the error
    estimate is the change between the last two Aitken values. Where r itself still drifts (by
    over 1e-4: slower than any power, like 1/log rho), the tail is not geometric and the error
    is the last Aitken step magnified by 1/(1 - r). Heights that settled to rounding give the last
    one; heights that change over the last decade at least as much as over the one before (log
    rho too) give +-inf, error 0; a nan height gives (nan, inf).
    """
    values = jax.vmap(height)(scale * 10.0 ** jnp.arange(6.0, 13.0))
    first, second = jnp.diff(values), jnp.diff(values, n=2)
    noise = 8 * jnp.finfo(values.dtype).eps * jnp.max(jnp.abs(values))
    settled = jnp.abs(first[-1]) <= noise  # converged to rounding: no tail left to sum
    flat = second == 0
    aitken = values[2:] - first[1:] ** 2 / jnp.where(flat, 1.0, second)
    aitken = jnp.where(flat, values[2:], aitken)
    limit = jnp.where(settled, values[-1], aitken[-1])
    ratios = first[1:] / jnp.where(first[:-1] == 0, 1.0, first[:-1])
    drift = jnp.abs(ratios[-1] - ratios[-2]) > 1e-4 * jnp.abs(ratios[-1])
    slow = jnp.abs(limit - values[-1]) / jnp.maximum(1 - jnp.abs(ratios[-1]), 1e-300)
    error = jnp.maximum(jnp.abs(aitken[-1] - aitken[-2]), 1e-16 * jnp.abs(limit))
    error = jnp.where(drift & ~flat[-1], jnp.maximum(error, slow), error)
    error = jnp.where(settled, noise, error)
    growing = ~settled & (jnp.abs(first[-1]) >= 0.999 * jnp.abs(first[-2]))
    infinite = jnp.sign(first[-1]) * jnp.inf
    limit, error = jnp.where(growing, infinite, limit), jnp.where(growing, 0.0, error)
    finite = jnp.all(jnp.isfinite(values))
    return jnp.where(finite, limit, jnp.nan), jnp.where(finite, error, jnp.inf)


class PowerSurface(AbstractSurface):
    """The paper's surface z = a (rho - h)**n, eq. (3).

    **Arguments:** `a` (units m^(1-n)), `h` (m), `n` (dimensionless), stored as float arrays so they
    can be differentiated and batched. Fractional n is defined for rho > h only; integer n < 0 is
    singular at rho = h.
    """

    a: Float[Array, "*batch"]
    h: Float[Array, "*batch"]
    n: Float[Array, "*batch"]

    def __init__(self, a: ArrayLike = 1.0, h: ArrayLike = 0.0, n: ArrayLike = 1.0):
        self.a = _as_float_array(a, "a", "PowerSurface")
        self.h = _as_float_array(h, "h", "PowerSurface")
        self.n = _as_float_array(n, "n", "PowerSurface")

    def parameter_units(self) -> dict[str, str]:
        return {"a": "m^(1-n)", "h": "m", "n": "1"}

    def height(self, rho: Scalar) -> Scalar:
        return self.a * guarded_power(rho - self.h, self.n)

    def in_domain(self, rho: Scalar) -> Bool[Array, ""]:
        slope_defined = power_domain(rho, self.h, self.n - 1) | (self.n == 0)
        return power_domain(rho, self.h, self.n) & slope_defined

    def inner_edge(self) -> Scalar:
        """h where the surface ends or is singular there (fractional or negative n), else 0."""
        ends = (self.n != jnp.round(self.n)) | (self.n < 0)
        return jnp.where(ends & (self.h > 0), self.h, 0.0)

    def height_at_infinity(self, scale: Scalar = 1.0) -> tuple[Scalar, Scalar]:
        """(0 for n < 0, a for n = 0, sign(a) inf for n > 0), exact."""
        limit = jnp.where(
            self.n < 0, 0.0, jnp.where(self.n == 0, self.a, jnp.sign(self.a) * jnp.inf)
        )
        return limit, jnp.zeros_like(limit)

    def domain_margin(self, rho: Scalar) -> Scalar:
        """rho - h for fractional n (defined for rho > h only), else 1 (no edge)."""
        return jnp.where(self.n == jnp.round(self.n), 1.0, rho - self.h)


class PowerSumSurface(AbstractSurface):
    """A sum of power terms z = sum_i a_i (rho - h)**n_i: a flexible profile for design.

    **Arguments:** `a`, `n`, equal-length sequences of coefficients and exponents; `h`, the common
    shift. The domain is the intersection of the terms' domains.
    """

    a: Float[Array, " terms"]
    n: Float[Array, " terms"]
    h: Float[Array, ""]

    def __init__(self, a: ArrayLike, n: ArrayLike, h: ArrayLike = 0.0):
        a, n = (
            _as_float_array(a, "a", "PowerSumSurface"),
            _as_float_array(n, "n", "PowerSumSurface"),
        )
        if a.ndim != 1 or a.shape != n.shape or a.size == 0:
            raise ValueError(
                f"PowerSumSurface needs two equal-length 1-D sequences a and n, got shapes "
                f"{a.shape} and {n.shape}."
            )
        self.a, self.n, self.h = a, n, _as_float_array(h, "h", "PowerSumSurface")

    def parameter_units(self) -> dict[str, str]:
        return {"h": "m"}

    def height(self, rho: Scalar) -> Scalar:
        return jnp.sum(self.a * guarded_power(rho - self.h, self.n))

    def in_domain(self, rho: Scalar) -> Bool[Array, ""]:
        ok = power_domain(rho, self.h, self.n) & power_domain(rho, self.h, self.n - 1)
        return jnp.all(ok | (self.n == 0))

    def inner_edge(self) -> Scalar:
        """h where a term ends or is singular there (fractional or negative n), else 0."""
        ends = jnp.any((self.n != jnp.round(self.n)) | (self.n < 0))
        return jnp.where(ends & (self.h > 0), self.h, 0.0)

    def height_at_infinity(self, scale: Scalar = 1.0) -> tuple[Scalar, Scalar]:
        """Exact: sign(a) inf of the highest positive power with a != 0, else the sum of the
        constant terms (n = 0); decaying terms (n < 0) vanish."""
        growing = (self.n > 0) & (self.a != 0)
        top = jnp.max(jnp.where(growing, self.n, -jnp.inf))
        lead = jnp.sum(jnp.where(growing & (self.n == top), self.a, 0.0))
        constant = jnp.sum(jnp.where(self.n == 0, self.a, 0.0))
        limit = jnp.where(jnp.any(growing), jnp.sign(lead) * jnp.inf, constant)
        return limit, jnp.zeros_like(limit)

    def domain_margin(self, rho: Scalar) -> Scalar:
        """rho - h if any exponent is fractional, else 1 (no edge)."""
        return jnp.where(jnp.all(self.n == jnp.round(self.n)), 1.0, rho - self.h)


class FunctionSurface(AbstractSurface):
    """A surface from any JAX function `fn(rho, params) -> z`, with differentiable `params`.

    **Arguments:** `fn`, a pure function of a scalar radius and a pytree of parameters; `params`,
    that pytree (its array leaves are what inverse design can fit); `domain`, an optional function
    `domain(rho, params) -> bool`; by default the surface is defined wherever f and f' are finite;
    `at_infinity`, the limit of f as rho -> inf where you know it (+-inf if f grows without
    bound), for the escape separatrix; by default it is extrapolated with an error estimate.
    """

    fn: Callable[[Scalar, Any], Scalar] = eqx.field(static=True)
    params: Any
    domain: Callable[[Scalar, Any], Any] | None = eqx.field(static=True)
    at_infinity: Float[Array, ""] | None

    def __init__(
        self,
        fn: Callable,
        params: Any = (),
        domain: Callable | None = None,
        at_infinity: ArrayLike | None = None,
    ):
        if not callable(fn):
            raise ValueError("FunctionSurface needs a callable fn(rho, params) -> z.")
        self.fn = fn
        self.at_infinity = (
            None
            if at_infinity is None
            else _as_float_array(at_infinity, "at_infinity", "FunctionSurface")
        )
        self.params = jax.tree.map(
            lambda v: _as_float_array(v, "params", "FunctionSurface"), params
        )
        self.domain = domain
        try:
            shape = jax.eval_shape(fn, jnp.asarray(1.0), self.params).shape
        except Exception as error:  # the user's function, called as the surface will call it
            raise ValueError(
                "FunctionSurface: fn must take (rho, params) and return the height z; calling "
                f"fn(rho, params) raised {type(error).__name__}: {error}"
            ) from None
        if shape != ():
            raise ValueError(
                f"FunctionSurface: fn(rho, params) must return a scalar height, got shape {shape}."
            )

    def height(self, rho: Scalar) -> Scalar:
        return self.fn(rho, self.params)

    def in_domain(self, rho: Scalar) -> Bool[Array, ""]:
        finite = jnp.isfinite(self.height(rho)) & jnp.isfinite(self.slope(rho))
        if self.domain is None:
            return finite
        return finite & jnp.asarray(self.domain(rho, self.params), dtype=bool)

    def inner_edge(self) -> Scalar:
        """0: a user profile is taken to reach the axis (its domain may say otherwise)."""
        return jnp.asarray(0.0)

    def height_at_infinity(self, scale: Scalar = 1.0) -> tuple[Scalar, Scalar]:
        """(at_infinity, 0) where it was given, else extrapolated (`extrapolated_limit`)."""
        if self.at_infinity is None:
            return extrapolated_limit(self.height, scale)
        return self.at_infinity, jnp.zeros_like(self.at_infinity)

    def domain_margin(self, rho: Scalar) -> Scalar:
        """1: no known edge; leaving `domain` is stopped by the vector field's NaN."""
        del rho
        return jnp.asarray(1.0)

"""The rotating saddle trap and the spinning bowl: a ball at the centre of z = (a x^2 + b y^2) / 2
turning at omega, linearised in the co-rotating frame, and its stability by Floquet theory.

With point contact (r = 0), spin s about the normal (the marble's; 0 for the rubber ball) and
body coordinates (xi, eta), the linear equations are (docs/models.md, "Moving surfaces")

    (1 + k) xi''  = P_xi  xi  + G_xi  eta',    P_xi  = omega^2 - g a + k s a omega,
    (1 + k) eta'' = P_eta eta - G_eta xi',     G_xi  = (2 + k) omega + k s b,

and P_eta, G_eta with a and b exchanged. Their exponents lambda solve
(1 + k)^2 mu^2 + B mu + C = 0 in mu = lambda^2, B = G_xi G_eta - (1 + k)(P_xi + P_eta),
C = P_xi P_eta: the centre is stable where both roots mu are negative and distinct, that is
B > 0, C > 0 and B^2 - 4 (1 + k)^2 C > 0. Each is a polynomial in omega, so the window edges
are their real roots. k = 0, s = 0 is Brouwer's point mass.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from numpy.polynomial import Polynomial

from .._core.checks import concrete_values
from .._core.types import Array, ArrayLike, Complex, Float, Scalar
from .._models.ball import RollingBall
from .._surfaces.height_field import Paraboloid
from .._surfaces.rotating import Rotating
from .floquet import Floquet, floquet_multipliers


def _trap_parameters(model: RollingBall):
    """(a, b, k, g) of a point ball on a turning paraboloid, checked."""
    surface = model.surface
    if not (
        model.state_names[:4] == ("x", "xdot", "y", "ydot")
        and isinstance(surface, Rotating)
        and isinstance(surface.surface, Paraboloid)
    ):
        raise ValueError(
            "The trap's linearisation needs sj.RollingBall(sj.Rotating(sj.Paraboloid(a, b), "
            "omega), ...): a ball on a turning paraboloid or saddle."
        )
    radius = concrete_values(model.radius)
    if radius is not None and np.any(radius != 0):
        raise ValueError("The trap's linearisation is derived for point contact (radius = 0).")
    return surface.surface.a, surface.surface.b, model.k, model.g


def _coefficients(a, b, k, g, spin, omega):
    p_xi = omega**2 - g * a + k * spin * a * omega
    p_eta = omega**2 - g * b + k * spin * b * omega
    g_xi = (2 + k) * omega + k * spin * b
    g_eta = (2 + k) * omega + k * spin * a
    return p_xi, p_eta, g_xi, g_eta


def corotating_matrix(model: RollingBall, spin: ArrayLike = 0.0) -> Float[Array, "4 4"]:
    """The matrix A of u' = A u, u = (xi, xi', eta, eta'): the ball at the centre of a turning
    paraboloid, linearised in the frame turning with it (at the model's omega)."""
    a, b, k, g = _trap_parameters(model)
    p_xi, p_eta, g_xi, g_eta = _coefficients(a, b, k, g, spin, model.surface.omega)
    zero, one, inertia = jnp.zeros_like(p_xi), jnp.ones_like(p_xi), 1 + k
    rows = [
        [zero, one, zero, zero],
        [p_xi / inertia, zero, zero, g_xi / inertia],
        [zero, zero, zero, one],
        [zero, -g_eta / inertia, p_eta / inertia, zero],
    ]
    return jnp.stack([jnp.stack(row) for row in rows])


def corotating_exponents(model: RollingBall, spin: ArrayLike = 0.0) -> Complex[Array, "4"]:
    """The four exponents lambda of the linearised motion about the centre, in the co-rotating
    frame; all imaginary where the ball is trapped. In the lab, over the period pi / omega,
    the Floquet multipliers are -exp(lambda pi / omega)."""
    return jnp.linalg.eigvals(corotating_matrix(model, spin))


def trap_windows(model: RollingBall, spin: float = 0.0) -> Float[np.ndarray, "W 2"]:
    """The intervals of omega > 0 (rad/s; the model's own omega is ignored) where the ball at
    the centre is linearly stable, from the closed-form conditions: rows (lower, upper), upper
    inf for a window that never closes. A clockwise turn is the mirror image: its windows are
    those of -spin, negated."""
    a, b, k, g = (float(np.asarray(v)) for v in _trap_parameters(model))
    rate = Polynomial([0.0, 1.0])
    p_xi, p_eta, g_xi, g_eta = _coefficients(a, b, k, g, float(spin), rate)
    linear = g_xi * g_eta - (1 + k) * (p_xi + p_eta)
    constant = p_xi * p_eta
    discriminant = linear**2 - 4 * (1 + k) ** 2 * constant
    edges = [0.0, np.inf]
    for condition in (linear, constant, discriminant):
        roots = condition.roots()
        real = roots[np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots.real))].real
        edges.extend(real[real > 0])
    edges = np.unique(edges)

    def stable(omega):
        return linear(omega) > 0 and constant(omega) > 0 and discriminant(omega) > 0

    windows = []
    for lower, upper in zip(edges[:-1], edges[1:], strict=True):
        probe = 2 * lower + 1 if np.isinf(upper) else 0.5 * (lower + upper)
        if stable(probe):
            if windows and windows[-1][1] == lower:
                windows[-1][1] = upper
            else:
                windows.append([lower, upper])
    return np.array(windows, dtype=float).reshape(-1, 2)


def stability_margins(floquet: Floquet) -> Float[Array, "3"]:
    """Smooth measures of a 4-dimensional Floquet problem's stability, each in [0, 1] where it is
    stable and crossing 0 at an edge: with the monodromy's characteristic polynomial
    p(rho) = rho^4 - A1 rho^3 + A2 rho^2 - A1 rho + 1 (its multipliers come in pairs rho, 1/rho;
    tau = rho + 1/rho the roots of tau^2 - A1 tau + A2 - 2), they are p(1) / 16,
    p(-1) / 16 (a multiplier reaching +1 or -1) and (tau1 - tau2)^2 / 16 (two pairs colliding
    on the unit circle, a Krein collision)."""
    monodromy = floquet.monodromy
    if monodromy.shape[-1] != 4:
        raise ValueError("stability_margins needs the monodromy of a 4-dimensional state.")
    trace = jnp.trace(monodromy)
    second = 0.5 * (trace**2 - jnp.trace(monodromy @ monodromy))
    margins = [2 - 2 * trace + second, 2 + 2 * trace + second, trace**2 - 4 * second + 8]
    return jnp.stack(margins) / 16


def _centre_floquet(model: RollingBall, omega: Scalar) -> Floquet:
    _trap_parameters(model)
    if model.has_spin:
        raise ValueError(
            "The trap's Floquet margins take the rubber ball (the marble's spin is a 5th state)."
        )
    model = eqx.tree_at(lambda m: m.surface.omega, model, omega)
    return floquet_multipliers(model, jnp.zeros(5), jnp.pi / jnp.abs(omega))


def trap_margin(model: RollingBall, omega: ArrayLike) -> Scalar:
    """The smallest stability margin (`stability_margins`) of the rubber ball at the centre of
    the turning paraboloid at rate omega, by Floquet theory over the period pi / omega:
    positive inside a window, negative outside, a smooth function of omega and of the model's
    parameters near an edge."""
    return jnp.min(stability_margins(_centre_floquet(model, omega)))


def _oriented_margin(omega: Scalar, args) -> Scalar:
    model, sign = args
    return sign * trap_margin(model, omega)


def trap_edge(model: RollingBall, lower: ArrayLike, upper: ArrayLike) -> Scalar:
    """The window edge between `lower` and `upper` (rad/s), where `trap_margin` changes sign,
    by bisection on the Floquet margin; differentiable (forward mode) in the model's
    parameters through the implicit function theorem. NaN where the bracket holds no edge."""
    lower, upper = jnp.asarray(lower, float), jnp.asarray(upper, float)
    # The margins at the ends orient the bisection and test the bracket: they need no tangent.
    fixed = jax.tree.map(lambda x: jax.lax.stop_gradient(x) if eqx.is_array(x) else x, model)
    at_lower, at_upper = trap_margin(fixed, lower), trap_margin(fixed, upper)
    solution = optx.root_find(
        _oriented_margin,
        optx.Bisection(rtol=1e-13, atol=1e-13, flip=False),  # no "detect": it would raise
        0.5 * (lower + upper),
        args=(model, jnp.where(at_lower <= at_upper, 1.0, -1.0)),
        options=dict(lower=lower, upper=upper),
        throw=False,
        max_steps=200,
    )
    found = (solution.result == optx.RESULTS.successful) & (at_lower * at_upper <= 0)
    return jnp.where(found, solution.value, jnp.nan)


def _log_robustness(omega: Scalar, model: RollingBall) -> Scalar:
    margins = stability_margins(_centre_floquet(model, omega))
    return jnp.mean(jnp.log(jnp.maximum(margins, jnp.finfo(float).tiny)))


def most_robust_rate(
    model: RollingBall, lower: ArrayLike, upper: ArrayLike
) -> tuple[Scalar, Scalar]:
    """The rate in the window (lower, upper) that makes the trap most robust: it maximises the
    geometric mean of the three stability margins, which vanishes at every edge. Returns the
    rate and that mean. Found by Nelder–Mead (optimistix) on the rate mapped into the window."""
    lower, upper = jnp.asarray(lower, float), jnp.asarray(upper, float)
    solution = optx.minimise(
        _robustness_loss,
        optx.NelderMead(rtol=1e-10, atol=1e-10),
        jnp.zeros(1),
        args=(model, lower, upper),
        throw=False,
        max_steps=500,
    )
    rate = _window_rate(solution.value, lower, upper)
    rate = jnp.where(solution.result == optx.RESULTS.successful, rate, jnp.nan)
    return rate, jnp.exp(-_robustness_loss(solution.value, (model, lower, upper)))


def _window_rate(z: Float[Array, "1"], lower: Scalar, upper: Scalar) -> Scalar:
    return lower + (upper - lower) * jax.nn.sigmoid(z[0])


def _robustness_loss(z: Float[Array, "1"], args) -> Scalar:
    model, lower, upper = args
    return -_log_robustness(_window_rate(z, lower, upper), model)

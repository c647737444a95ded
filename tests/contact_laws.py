"""Contact laws of a rigid ball on z = f(x, y): geometry, Newton-Euler solves, impulses.

Test-only, plain numpy/scipy, written without ``spherejax``; docs/contact-modes.md derives every
formula.  A state is y = (c, v, w, lost) (centre, velocity, angular velocity, the energy lost so
far); the functions here read its first nine components.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize


@dataclass(frozen=True)
class Surface:
    """z = f(x, y) with its gradient (2,) and Hessian (2, 2), all plain floats."""

    f: object
    grad: object
    hess: object


@dataclass(frozen=True)
class Params:
    """The ball and the contact laws; mu_s None is unbounded friction."""

    radius: float
    k: float
    g: float
    m: float
    mu_s: float | None
    mu_k: float | None
    e: float
    rolling: str
    landing_speed: float


@dataclass(frozen=True)
class Contact:
    """Geometry at the nearest surface point p of a state."""

    p: np.ndarray
    n: np.ndarray
    ndot: np.ndarray
    nh: float  # n . h, the normal acceleration the offset surface imposes
    gap: float  # signed distance from the centre to the surface, minus r


def _cross(a, b):
    """a x b for 3-vectors (numpy.cross is slow on single vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _solve2(A, b):
    """A^-1 b for a 2 x 2 matrix by Cramer's rule."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return np.array([A[1, 1] * b[0] - A[0, 1] * b[1], A[0, 0] * b[1] - A[1, 0] * b[0]]) / det


def nearest_point(surface, c, guess=None):
    """Nearest surface point to c: Newton on phi(p) = |c - P(p)|^2 / 2, scipy as a fallback.

    **Arguments:** surface, c (3,), guess (2,) or None (then c's horizontal position).
    **Returns:** p (2,).
    """
    p = np.array(c[:2] if guess is None else guess, dtype=float)
    for _ in range(30):
        gr, H = np.asarray(surface.grad(*p)), np.asarray(surface.hess(*p))
        dz = c[2] - surface.f(*p)
        grad_phi = (p - c[:2]) - dz * gr
        hess_phi = np.eye(2) + np.outer(gr, gr) - dz * H
        det = hess_phi[0, 0] * hess_phi[1, 1] - hess_phi[0, 1] ** 2
        if hess_phi[0, 0] <= 0.0 or det <= 0.0:  # not a minimum
            break
        step = _solve2(hess_phi, grad_phi)
        p = p - step
        if np.linalg.norm(step) <= 1e-15 * (1.0 + np.linalg.norm(p)):
            return p
    res = minimize(
        lambda q: 0.5 * np.sum((c - np.array([q[0], q[1], surface.f(*q)])) ** 2),
        p,
        method="BFGS",
        options={"gtol": 1e-14},
    )
    return res.x


def contact(surface, prm, y, guess=None):
    """The contact geometry of state y (its first 9 components used).

    **Arguments:** surface, prm, y, guess for the nearest point.
    **Returns:** a Contact.
    """
    c, v, r = y[:3], y[3:6], prm.radius
    p = nearest_point(surface, c, guess)
    gr, H = np.asarray(surface.grad(*p)), np.asarray(surface.hess(*p))
    u = np.array([-gr[0], -gr[1], 1.0])
    s = np.linalg.norm(u)
    n = u / s
    du = np.zeros((2, 3))
    du[:, :2] = -H  # du[i] = d u / d p_i
    dn = du / s - np.outer(du @ u, u) / s**3  # dn[i] = d n / d p_i
    J = np.array([[1.0, 0.0, gr[0]], [0.0, 1.0, gr[1]]]) + r * dn  # rows d c / d p_i
    pdot = _solve2(J @ J.T, J @ v)
    ndot = pdot @ dn
    nh = n[2] * pdot @ H @ pdot - r * ndot @ ndot
    gap = (c - np.array([p[0], p[1], surface.f(*p)])) @ n - r
    return Contact(p, n, ndot, nh, gap)


def _tangents(n):
    t1 = _cross(n, np.eye(3)[np.argmin(np.abs(n))])
    t1 /= np.linalg.norm(t1)
    return t1, _cross(n, t1)


def rolling_solve(prm, y, ct):
    """Rolling: solve Newton-Euler with the no-slip and contact constraints.

    **Arguments:** prm, y (state), ct (its Contact).
    **Returns:** (a, wdot, R, tau): accelerations, contact force, torque about n (0 for marble).
    """
    r, m, w, n = prm.radius, prm.m, y[6:9], ct.n
    rubber = prm.rolling == "rubber"
    size = 10 if rubber else 9
    A, b = np.zeros((size, size)), np.zeros(size)
    A[0:3, 0:3], A[0:3, 6:9], b[2] = m * np.eye(3), -np.eye(3), -m * prm.g  # m a - R = m g_vec
    A[3:6, 3:6] = prm.k * m * r**2 * np.eye(3)  # I wdot + r n x R - tau n = 0
    A[3:6, 6:9] = r * np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    A[6, 0:3], b[6] = n, ct.nh  # n . a = n . h
    for i, t in enumerate(_tangents(n)):  # t . (a - r wdot x n - r w x ndot) = 0
        A[7 + i, 0:3], A[7 + i, 3:6] = t, -r * _cross(n, t)
        b[7 + i] = r * t @ _cross(w, ct.ndot)
    if rubber:  # d/dt (w . n) = 0
        A[3:6, 9], A[9, 3:6], b[9] = -n, n, -w @ ct.ndot
    x = np.linalg.solve(A, b)
    return x[0:3], x[3:6], x[6:9], (x[9] if rubber else 0.0)


def sliding_solve(prm, y, ct, u):
    """Sliding with kinetic friction -mu_k N u at the contact point.

    **Arguments:** prm, y, ct, u the unit slip direction.
    **Returns:** (a, wdot, N).
    """
    r, m, n = prm.radius, prm.m, ct.n
    A, b = np.zeros((7, 7)), np.zeros(7)
    A[0:3, 0:3], A[0:3, 6], b[2] = m * np.eye(3), -(n - prm.mu_k * u), -m * prm.g
    A[3:6, 3:6] = prm.k * m * r**2 * np.eye(3)
    A[3:6, 6] = -r * prm.mu_k * _cross(n, u)  # I wdot = (-r n) x N (n - mu_k u)
    A[6, 0:3], b[6] = n, ct.nh
    x = np.linalg.solve(A, b)
    return x[0:3], x[3:6], x[6]


def slip_velocity(prm, y, n):
    """The contact point's velocity v - r w x n."""
    return y[3:6] - prm.radius * _cross(y[6:9], n)


def energy(prm, y):
    """Mechanical energy m |v|^2 / 2 + I |w|^2 / 2 + m g c_z."""
    v, w = y[3:6], y[6:9]
    inertia = prm.k * prm.m * prm.radius**2
    return 0.5 * prm.m * v @ v + 0.5 * inertia * w @ w + prm.m * prm.g * y[2]


def speed_scale(prm, y):
    """|v| + r |w| + sqrt(g r): the speed against which small slips are judged."""
    return (
        np.linalg.norm(y[3:6]) + prm.radius * np.linalg.norm(y[6:9]) + np.sqrt(prm.g * prm.radius)
    )


def rolling_normal_force(prm, y, ct):
    """N = R . n of rolling at y."""
    return rolling_solve(prm, y, ct)[2] @ ct.n


def friction_margin(prm, y, ct):
    """mu_s N - |F_t| of rolling at y."""
    R = rolling_solve(prm, y, ct)[2]
    N = R @ ct.n
    return prm.mu_s * N - np.linalg.norm(R - N * ct.n)


def impulse(prm, y, n, force_stick=False):
    """Apply the impact impulse at the contact point -r n.

    Newton's restitution gives J_n = m (1 + e) |v_n|; stopping the slip v_t needs
    J_t = -k m v_t / (1 + k), kept if |J_t| <= mu_s J_n (or forced), else -mu_k J_n v_t / |v_t|.
    **Returns:** (the new 10-state, whether the contact point sticks).
    """
    m, r, k = prm.m, prm.radius, prm.k
    vn = y[3:6] @ n
    jn = m * (1.0 + prm.e) * max(-vn, 0.0)
    vs = slip_velocity(prm, y, n)
    vt = vs - (vs @ n) * n
    stick = force_stick or prm.mu_s is None or k * m * np.linalg.norm(vt) / (1 + k) <= prm.mu_s * jn
    jt = -k * m * vt / (1.0 + k) if stick else -prm.mu_k * jn * vt / np.linalg.norm(vt)
    J = jn * n + jt
    out = y.copy()
    out[3:6] += J / m
    out[6:9] += _cross(-r * n, J) / (k * m * r**2)
    if stick and prm.rolling == "rubber":
        out[6:9] -= (out[6:9] @ n) * n
    return out, stick

"""Independent Newton-Euler reference for a ball that rolls, slides, flies and bounces.

Test-only oracle in plain numpy/scipy; it imports nothing from ``spherejax`` and shares no code
with it.  The derivation is in docs/contact-modes.md; in short, for a ball of mass m, radius r,
inertia I = k m r^2 on z = f(x, y) under gravity (0, 0, -g), with the state
y = (c, v, w) (centre, its velocity, angular velocity; lab frame):

* contact: p is the surface point nearest to c (Newton on the analytic gradient and Hessian of
  f), n(p) the upward unit normal, c = p + r n.  The centre moves on the offset surface, so
  n . a = n . h with n . h = n_z pdot^T Hess(f) pdot - r |ndot|^2, pdot the contact point's rate
  and ndot = (dn/dp) pdot;
* rolling: unknowns a, wdot, R (and a torque tau about n for "rubber"); Newton m a = m g_vec + R,
  Euler I wdot = (-r n) x R + tau n, the normal constraint above, the two tangential components
  of d/dt (v - r w x n) = 0, and for "rubber" d/dt (w . n) = 0: one numpy.linalg.solve;
* sliding: R = N (n - mu_k u), u = v_s / |v_s|, v_s = v - r w x n; unknowns a, wdot, N;
* flying: a = g_vec, wdot = 0.

The transitions are terminal solve_ivp events (DOP853, rtol = atol = 1e-12) with a direction;
a Python loop runs one segment per mode and maps the state across each transition (impulse laws
at an impact).  A tenth state component integrates the work of sliding friction, and every
transition map adds its loss of mechanical energy, so energy + energy_lost is constant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize

ROLLING, SLIDING, FLYING = "rolling", "sliding", "flying"
LIFTOFF, IMPACT, SLIP, GRIP = "liftoff", "impact", "slip", "grip"
RTOL = ATOL = 1e-12
SLIP_FLOOR = 1e-10  # below this |v_s| (times the speed scale) the segment's slip direction is used
GRIP_RESIDUAL = (
    1e-7  # a GRIP event with |v_s| above this (times the scale) re-anchors the direction
)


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


@dataclass(frozen=True)
class Event:
    """One transition: time, kind, the mode after it, the 10-state before and after."""

    t: float
    kind: str
    mode_after: str
    y_before: np.ndarray
    y_after: np.ndarray


@dataclass(frozen=True)
class Result:
    """A run: its events, samples (t, y (T, 9), mode, energy, energy_lost) and its end."""

    events: list
    t: np.ndarray
    y: np.ndarray
    mode: np.ndarray
    energy: np.ndarray
    energy_lost: np.ndarray
    status: str
    t_end: float
    y_end: np.ndarray
    lost_end: float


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


def _scale(prm, y):
    return (
        np.linalg.norm(y[3:6]) + prm.radius * np.linalg.norm(y[6:9]) + np.sqrt(prm.g * prm.radius)
    )


class _Segment:
    """Right-hand side and events of one mode, with a warm start for the nearest point."""

    def __init__(self, surface, prm, mode, u0):
        self.surface, self.prm, self.mode, self.u0 = surface, prm, mode, u0
        self.guess = None

    def ct(self, y):
        ct = contact(self.surface, self.prm, y, self.guess)
        self.guess = ct.p
        return ct

    def direction(self, y, ct):
        vs = slip_velocity(self.prm, y, ct.n)
        norm = np.linalg.norm(vs)
        return vs / norm if norm > SLIP_FLOOR * _scale(self.prm, y) else self.u0

    def rhs(self, _t, y):
        prm, out = self.prm, np.zeros(10)
        out[0:3] = y[3:6]
        if self.mode == FLYING:
            out[5] = -prm.g
            return out
        ct = self.ct(y)
        if self.mode == ROLLING:
            out[3:6], out[6:9] = rolling_solve(prm, y, ct)[:2]
            return out
        u = self.direction(y, ct)
        out[3:6], out[6:9], N = sliding_solve(prm, y, ct, u)
        out[9] = prm.mu_k * N * np.linalg.norm(slip_velocity(prm, y, ct.n))
        return out

    def sliding_normal_force(self, y):
        ct = self.ct(y)
        return sliding_solve(self.prm, y, ct, self.direction(y, ct))[2]

    def events(self):
        """(kind, function) pairs; each function is terminal with its direction."""
        prm, found = self.prm, []
        if self.mode == FLYING:
            found.append((IMPACT, lambda t, y: self.ct(y).gap))
        elif self.mode == ROLLING:
            found.append((LIFTOFF, lambda t, y: _rolling_normal_force(prm, y, self.ct(y))))
            if prm.mu_s is not None:
                found.append((SLIP, lambda t, y: _friction_margin(prm, y, self.ct(y))))
        else:
            found.append((LIFTOFF, lambda t, y: self.sliding_normal_force(y)))
            found.append((GRIP, lambda t, y: slip_velocity(prm, y, self.ct(y).n) @ self.u0))
        for _, fn in found:
            fn.terminal, fn.direction = True, -1.0
        return found


def _rolling_normal_force(prm, y, ct):
    return rolling_solve(prm, y, ct)[2] @ ct.n


def _friction_margin(prm, y, ct):
    """mu_s N - |F_t| of rolling at y."""
    R = rolling_solve(prm, y, ct)[2]
    N = R @ ct.n
    return prm.mu_s * N - np.linalg.norm(R - N * ct.n)


def _impulse(prm, y, n, force_stick=False):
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


def _enter_contact(surface, prm, y):
    """Put a touching ball in contact: (mode, state, slip direction), FLYING for a graze.

    The centre is put on the offset surface and the normal velocity removed; a slip too small
    to slide (or any slip under unbounded friction) is stopped by a sticking impulse.
    """
    ct = contact(surface, prm, y)
    out = y.copy()
    out[0:3] = np.array([*ct.p, surface.f(*ct.p)]) + prm.radius * ct.n
    out[3:6] -= (out[3:6] @ ct.n) * ct.n
    vs = slip_velocity(prm, out, ct.n)
    if prm.mu_s is None or np.linalg.norm(vs) <= 1e-9 * _scale(prm, out):
        out = _impulse(prm, out, ct.n, force_stick=True)[0]
        ct = contact(surface, prm, out, ct.p)
        R = rolling_solve(prm, out, ct)[2]
        N = R @ ct.n
        friction = R - N * ct.n
        if N < 0.0:
            return FLYING, out, None
        if prm.mu_s is not None and np.linalg.norm(friction) > prm.mu_s * N:
            return SLIDING, out, -friction / np.linalg.norm(friction)
        return ROLLING, out, None
    u = vs / np.linalg.norm(vs)
    if sliding_solve(prm, out, ct, u)[2] < 0.0:
        return FLYING, out, None
    return SLIDING, out, u


def _transition(surface, prm, mode, kind, y, seg):
    """Map the state across an event: (kind recorded or None, mode after, state, direction)."""
    ct = contact(surface, prm, y, seg.guess)
    if kind == LIFTOFF:
        return LIFTOFF, FLYING, y.copy(), None
    if kind == SLIP:
        R = rolling_solve(prm, y, ct)[2]
        friction = R - (R @ ct.n) * ct.n
        return SLIP, SLIDING, y.copy(), -friction / np.linalg.norm(friction)
    if kind == GRIP:
        vs = slip_velocity(prm, y, ct.n)
        if np.linalg.norm(vs) > GRIP_RESIDUAL * _scale(prm, y):  # the slip turned, not stopped
            return None, SLIDING, y.copy(), vs / np.linalg.norm(vs)
        after, out, u = _enter_contact(surface, prm, y)
        return (GRIP if after == ROLLING else None), after, out, u
    out = _impulse(prm, y, ct.n)[0]
    if prm.e * max(-(y[3:6] @ ct.n), 0.0) > prm.landing_speed:
        return IMPACT, FLYING, out, None
    after, out, u = _enter_contact(surface, prm, out)
    return IMPACT, after, out, u


def _classify(surface, prm, y):
    """The mode of a start: contact, flying, or a ValueError inside or moving into the surface."""
    ct = contact(surface, prm, y)
    tol = 1e-9 * prm.radius
    if ct.gap < -tol:
        raise ValueError(f"the ball starts inside the surface (gap {ct.gap:.3g}); raise its centre")
    vn = y[3:6] @ ct.n
    if ct.gap > tol or vn > 1e-9 * _scale(prm, y):
        return FLYING, y.copy(), None
    if vn < -1e-9 * _scale(prm, y):
        raise ValueError("the ball starts touching the surface and moving into it")
    return _enter_contact(surface, prm, y)


def _check(radius, k, g, m, mu_s, mu_k, e, rolling, landing_speed, max_events):
    """ValueError for parameters outside the model; returns mu_k resolved."""
    if not (radius > 0 and k > 0 and g > 0 and m > 0):
        raise ValueError("radius, k, g and m must be > 0 (k = 0, a point mass, is not modelled)")
    mu_k = mu_s if mu_k is None else mu_k
    if mu_s is None and mu_k is not None:
        raise ValueError("mu_k needs a finite mu_s")
    if mu_s is not None and not 0 <= mu_k <= mu_s:
        raise ValueError(f"need 0 <= mu_k <= mu_s, got mu_k={mu_k}, mu_s={mu_s}")
    if not 0 <= e <= 1:
        raise ValueError(f"e must lie in [0, 1], got {e}")
    if rolling not in ("marble", "rubber"):
        raise ValueError(f"rolling must be 'marble' or 'rubber', got {rolling!r}")
    if landing_speed < 0 or max_events < 1:
        raise ValueError("landing_speed must be >= 0 and max_events >= 1")
    return mu_k


def simulate(surface_fn, grad_fn, hess_fn, y0, t1, *, radius, k=0.4, g=1.0, m=1.0, mu_s=None,
             mu_k=None, e=0.0, rolling="marble", landing_speed=0.0, max_events=64, t0=0.0,
             ts=None, num_points=1001, rtol=RTOL, atol=ATOL):  # fmt: skip
    """Run the ball from y0 at t0 to t1 through its modes and transitions.

    **Arguments:** the height f(x, y), its gradient (2,) and Hessian (2, 2) as float functions;
    y0 = (c, v, w) (9,); t1; the ball (radius, k, g, m); friction mu_s (None: unbounded) and
    mu_k (None: mu_s); restitution e; rolling "marble" or "rubber"; a rebound at most
    landing_speed lands; max_events; samples at ts (default num_points from t0 to the end).
    **Returns:** a Result; its status is "success" or "max_events".
    """
    mu_k = _check(radius, k, g, m, mu_s, mu_k, e, rolling, landing_speed, max_events)
    prm = Params(radius, k, g, m, mu_s, mu_k, e, rolling, landing_speed)
    surface = Surface(surface_fn, grad_fn, hess_fn)
    y0 = np.asarray(y0, dtype=float)
    if y0.shape != (9,) or not t1 > t0:
        raise ValueError("y0 must have shape (9,) and t1 must exceed t0")
    mode, y, u0 = _classify(surface, prm, np.append(y0, 0.0))
    y[9] = energy(prm, np.append(y0, 0.0)) - energy(prm, y)
    t, segments, events, status = t0, [], [], "success"
    for _ in range(100 * max_events):
        seg = _Segment(surface, prm, mode, u0)
        kinds, fns = zip(*seg.events(), strict=True)
        sol = solve_ivp(seg.rhs, (t, t1), y, method="DOP853", rtol=rtol, atol=atol,
                        events=fns, dense_output=True)  # fmt: skip
        if sol.status < 0:
            raise RuntimeError(sol.message)
        if sol.status == 0:
            segments.append((t, t1, sol.sol, mode))
            t, y = t1, sol.y[:, -1]
            break
        i = min(
            (j for j in range(len(fns)) if len(sol.t_events[j])), key=lambda j: sol.t_events[j][0]
        )
        t_ev, y_ev = sol.t_events[i][0], sol.y_events[i][0]
        segments.append((t, t_ev, sol.sol, mode))
        kind, mode, y, u0 = _transition(surface, prm, mode, kinds[i], y_ev, seg)
        y[9] = y_ev[9] + energy(prm, y_ev) - energy(prm, y)
        t = t_ev
        if kind is not None:
            events.append(Event(t, kind, mode, y_ev, y.copy()))
            if len(events) >= max_events:
                status = "max_events"
                break
    else:
        raise RuntimeError("the slip direction kept turning: too many re-anchored segments")
    return _sample(prm, segments, events, status, t, y, t0, ts, num_points)


def _sample(prm, segments, events, status, t_end, y_end, t0, ts, num_points):
    """Evaluate the segments' dense output at the sample times."""
    ts = np.linspace(t0, t_end, num_points) if ts is None else np.asarray(ts, dtype=float)
    ys, modes = np.full((len(ts), 10), np.nan), np.full(len(ts), "", dtype=object)
    for j, (ta, tb, dense, mode) in enumerate(segments):
        last = j == len(segments) - 1
        sel = (ts >= ta) & ((ts < tb) | (last & (ts <= tb)))
        if tb > ta and sel.any():
            ys[sel] = dense(ts[sel]).T
            modes[sel] = mode
    en = np.array([energy(prm, y) if np.isfinite(y[0]) else np.nan for y in ys])
    return Result(events, ts, ys[:, :9], modes, en, ys[:, 9], status, t_end, y_end[:9], y_end[9])

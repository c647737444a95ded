"""Independent Newton-Euler reference for a ball that rolls, slides, flies and bounces.

Test-only oracle in plain numpy/scipy; it imports nothing from ``spherejax`` and shares no code
with it.  The contact laws are in contact_laws.py, their derivation in docs/contact-modes.md; in
short, for a ball of mass m, radius r,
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
from contact_laws import (
    Params,
    Surface,
    contact,
    energy,
    friction_margin,
    impulse,
    rolling_normal_force,
    rolling_solve,
    sliding_solve,
    slip_velocity,
    speed_scale,
)
from scipy.integrate import solve_ivp

ROLLING, SLIDING, FLYING = "rolling", "sliding", "flying"
LIFTOFF, IMPACT, SLIP, GRIP = "liftoff", "impact", "slip", "grip"
RTOL = ATOL = 1e-12
SLIP_FLOOR = 1e-10  # below this |v_s| (times the speed scale) the segment's slip direction is used
# a GRIP event with |v_s| above this (times the speed scale) re-anchors the slip direction
GRIP_RESIDUAL = 1e-7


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
        return vs / norm if norm > SLIP_FLOOR * speed_scale(self.prm, y) else self.u0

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
            found.append((LIFTOFF, lambda t, y: rolling_normal_force(prm, y, self.ct(y))))
            if prm.mu_s is not None:
                found.append((SLIP, lambda t, y: friction_margin(prm, y, self.ct(y))))
        else:
            found.append((LIFTOFF, lambda t, y: self.sliding_normal_force(y)))
            found.append((GRIP, lambda t, y: slip_velocity(prm, y, self.ct(y).n) @ self.u0))
        for _, fn in found:
            fn.terminal, fn.direction = True, -1.0
        return found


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
    if prm.mu_s is None or np.linalg.norm(vs) <= 1e-9 * speed_scale(prm, out):
        out = impulse(prm, out, ct.n, force_stick=True)[0]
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


def _transition(surface, prm, kind, y, seg):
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
        if np.linalg.norm(vs) > GRIP_RESIDUAL * speed_scale(prm, y):  # the slip turned, not stopped
            return None, SLIDING, y.copy(), vs / np.linalg.norm(vs)
        after, out, u = _enter_contact(surface, prm, y)
        return (GRIP if after == ROLLING else None), after, out, u
    out = impulse(prm, y, ct.n)[0]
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
    if ct.gap > tol or vn > 1e-9 * speed_scale(prm, y):
        return FLYING, y.copy(), None
    if vn < -1e-9 * speed_scale(prm, y):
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
        kind, mode, y, u0 = _transition(surface, prm, kinds[i], y_ev, seg)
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

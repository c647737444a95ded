"""Independent Newtonian reference (scipy, float64) for the rolling sphere.

A point sphere (moment of inertia k m r^2, r -> 0) rolls without slipping or normal spin on
z = F(rho), F = sum_i a_i (rho - h)^n_i.  State (x, y, vx, vy); G(x, y) = F(rho(x, y)) has
  grad G = F' (c, s),  c = x/rho, s = y/rho,
  G_xx = F'' c^2 + F' s^2/rho,  G_yy = F'' s^2 + F' c^2/rho,  G_xy = (F'' - F'/rho) c s,
and az = Gx ax + Gy ay + Q with Q = v^T Hess(G) v.  With B = (-m g z_hat + F_d)/m, projecting
(1 + k) a_t = B_t on the tangents e1 = (1, 0, Gx), e2 = (0, 1, Gy) gives the 2x2 system
  (I + grad G grad G^T) (ax, ay) = (B.e_i / (1 + k) - G_i Q)_i,  det = 1 + |grad G|^2,
solved by Cramer's rule.  With n_hat = (-Gx, -Gy, 1)/sqrt(det): a.n_hat = Q/sqrt(det), so
  N = m (a.n_hat + g n_z) = m (Q + g)/sqrt(det),
and lift-off is Q + g crossing zero.  Drag F_d = -(sum_j c_j |v|^j) v_hat, |v| the 3-D speed.

Events are checked at N_SAMPLES interior points of every DOP853 step plus its end, and the first
crossing is refined with brentq on the step's dense output; a dip shorter than a sample spacing
can still be missed.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import DOP853
from scipy.optimize import brentq

KINDS = ("liftoff", "steep", "axis")
N_SAMPLES = 8  # interior points checked per step, besides the step end


@dataclass(frozen=True)
class Stop:
    """First event of a run: kind in ("liftoff", "steep", "axis", "end"), time, polar state."""

    kind: str
    t: float
    state_polar: tuple


def _terms(surface):
    """(coefficient, exponent) pairs of F' and F'' for F = sum a_i (rho - h)^n_i."""
    a, n, h = surface
    d1 = [(ai * ni, ni - 1) for ai, ni in zip(a, n, strict=True) if ai * ni != 0]
    d2 = [
        (ai * ni * (ni - 1), ni - 2) for ai, ni in zip(a, n, strict=True) if ai * ni * (ni - 1) != 0
    ]
    return d1, d2, float(h)


def _slopes(rho, terms):
    """F'(rho), F''(rho) for a float or an ndarray rho."""
    u = rho - terms[2]
    f1 = f2 = 0.0 * u
    for c, e in terms[0]:
        f1 = f1 + c * u**e
    for c, e in terms[1]:
        f2 = f2 + c * u**e
    return f1, f2


def _accel(x, y, vx, vy, terms, k, g, m, coeffs, line=None):
    """Plain-float Newton solve: (ax, ay, Q, Gx, Gy).

    ``line`` = (ux, uy) marks purely radial motion along u: rho is then the signed coordinate
    x.u, which continues F smoothly through the axis (needed only to locate the axis event).
    """
    if line is None:
        rho = math.hypot(x, y)
        c, s = x / rho, y / rho
        d1, d2 = _slopes(rho, terms)
        hxx = d2 * c * c + d1 * s * s / rho
        hyy = d2 * s * s + d1 * c * c / rho
        hxy = (d2 - d1 / rho) * c * s
    else:  # transverse velocity is zero: keep only the radial part F'' u u^T of the Hessian
        c, s = line
        d1, d2 = _slopes(x * c + y * s, terms)
        hxx, hyy, hxy = d2 * c * c, d2 * s * s, d2 * c * s
    gx, gy = d1 * c, d1 * s
    q = hxx * vx * vx + 2.0 * hxy * vx * vy + hyy * vy * vy
    bx = by = 0.0
    bz = -g
    if coeffs:
        vz = gx * vx + gy * vy
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        if speed > 0.0:
            mag = sum(cj * speed**j for j, cj in enumerate(coeffs, 1)) / (m * speed)
            bx, by, bz = -mag * vx, -mag * vy, bz - mag * vz
    b1 = (bx + gx * bz) / (1.0 + k) - gx * q
    b2 = (by + gy * bz) / (1.0 + k) - gy * q
    det = 1.0 + gx * gx + gy * gy
    ax = ((1.0 + gy * gy) * b1 - gx * gy * b2) / det
    ay = ((1.0 + gx * gx) * b2 - gx * gy * b1) / det
    return ax, ay, q, gx, gy


def newton_rhs(state, surface, k, g, m=1.0, coeffs=()):
    """d/dt (x, y, vx, vy) from Newton's law in Cartesian coordinates."""
    x, y, vx, vy = (float(v) for v in state)
    ax, ay = _accel(x, y, vx, vy, _terms(surface), k, g, m, tuple(coeffs))[:2]
    return np.array([vx, vy, ax, ay])


def normal_force(state, surface, k, g, m=1.0, coeffs=()):
    """Physical normal force N = m (a.n_hat + g n_z); N < 0 means lift-off."""
    x, y, vx, vy = (float(v) for v in state)
    ax, ay, q, gx, gy = _accel(x, y, vx, vy, _terms(surface), k, g, m, tuple(coeffs))
    az = gx * ax + gy * ay + q
    root = math.sqrt(1.0 + gx * gx + gy * gy)
    return m * ((-gx * ax - gy * ay + az) / root + g / root)


def _conditions(y, terms, g, max_slope, line):
    """Event functions, positive while nothing happened: (Q + g, max_slope - |F'|, rho)."""
    x, yy, vx, vy = y
    if line is None:
        rho = np.hypot(x, yy)
        vr, vt = (x * vx + yy * vy) / rho, (x * vy - yy * vx) / rho
        d1, d2 = _slopes(rho, terms)
        lift = d2 * vr * vr + d1 * vt * vt / rho + g
    else:
        rho = x * line[0] + yy * line[1]
        vr = vx * line[0] + vy * line[1]
        d1, d2 = _slopes(rho, terms)
        lift = d2 * vr * vr + g
    return np.array([lift, max_slope - np.abs(d1), rho])


def _to_polar(y, phi_ref, line=None):
    """Cartesian state to (rho, rhodot, phi, phidot), phi unwrapped next to phi_ref."""
    x, yy, vx, vy = (float(v) for v in y)
    if line is not None:  # radial line: signed rho, so the axis state is (~0, rhodot, phi0, 0)
        return x * line[0] + yy * line[1], vx * line[0] + vy * line[1], phi_ref, 0.0
    rho = math.hypot(x, yy)
    phi = math.atan2(yy, x)
    phi += 2.0 * math.pi * round((phi_ref - phi) / (2.0 * math.pi))
    return rho, (x * vx + yy * vy) / rho, phi, (x * vy - yy * vx) / rho**2


def _crossing(conds, dense, i, lo, hi):
    """Sign-change time of condition i in [lo, hi] on the dense output, to float64 precision."""
    if conds(dense(lo))[i] <= 0.0:  # already crossed at the step start (rounding)
        return float(lo)
    return brentq(lambda t: conds(dense(t))[i], lo, hi, xtol=1e-14 * max(1.0, abs(hi)), maxiter=200)


def first_stop(
    surface, k, g, y0_polar, t1, m=1.0, coeffs=(), max_slope=1e4, rtol=1e-13, atol=1e-15
):
    """Integrate with DOP853 until the first lift-off, steep, axis event, or t1 ("end")."""
    terms, coeffs = _terms(surface), tuple(coeffs)
    rho0, rhodot0, phi0, phidot0 = (float(v) for v in y0_polar)
    c0, s0 = math.cos(phi0), math.sin(phi0)
    y0 = [
        rho0 * c0,
        rho0 * s0,
        rhodot0 * c0 - rho0 * phidot0 * s0,
        rhodot0 * s0 + rho0 * phidot0 * c0,
    ]
    # rho = |x| only touches zero; on a purely radial line use the signed coordinate instead
    line = (c0, s0) if phidot0 == 0.0 else None

    def rhs(_t, s):
        x, y, vx, vy = s.tolist()
        ax, ay = _accel(x, y, vx, vy, terms, k, g, m, coeffs, line)[:2]
        return np.array([vx, vy, ax, ay])

    def conds(y):
        return _conditions(y, terms, g, max_slope, line)

    start = conds(np.array(y0))
    for i in range(3):
        if start[i] <= 0.0:
            return Stop(KINDS[i], 0.0, (rho0, rhodot0, phi0, phidot0))
    solver = DOP853(rhs, 0.0, y0, t1, rtol=rtol, atol=atol)
    phi_ref = phi0
    while solver.status == "running":
        solver.step()
        if solver.status == "failed":
            raise RuntimeError(f"DOP853 failed at t={solver.t}")
        ta, tb = solver.t_old, solver.t
        dense = solver.dense_output()
        ts = np.linspace(ta, tb, N_SAMPLES + 2)
        vals = conds(dense(ts[1:]))
        hit = np.nonzero((vals <= 0.0).any(axis=0))[0]
        if hit.size:
            j = hit[0] + 1
            lo, hi = ts[j - 1], ts[j]
            best = None
            for i in np.nonzero(vals[:, j - 1] <= 0.0)[0]:
                root = _crossing(conds, dense, i, lo, hi)
                if best is None or root < best[1]:
                    best = (KINDS[i], root)
            return Stop(best[0], best[1], _to_polar(dense(best[1]), phi_ref, line))
        phi_ref = _to_polar(solver.y, phi_ref, line)[2]
    return Stop("end", float(t1), _to_polar(solver.y, phi_ref, line))


WELL = ((-1.0,), (-1,), 0.0)  # z = -1/rho
CONE = ((1.0,), (1,), 0.0)  # z = rho: N = m (g + rho phidot^2)/sqrt(2) > 0, never lifts off
BUMP = ((0.3, -0.05), (2, 4), 0.0)  # bowl with a rim at rho = sqrt(3), falling away outside
HARD_CASE = {
    "surface": WELL,
    "k": 0.4,
    "g": 1.0,
    "m": 1.0,
    "coeffs": (),
    "y0_polar": (476 / 31, 0.0, 0.0, 0.0019019421999578443),
    "t1": 300.0,
}


def _case(surface, k, coeffs, y0, t1):
    """One case dict, keyed like the arguments of first_stop."""
    return {
        "surface": surface,
        "k": k,
        "g": 1.0,
        "m": 1.0,
        "coeffs": coeffs,
        "y0_polar": tuple(float(v) for v in y0),
        "t1": float(t1),
    }


def liftoff_cases(count=500, seed=0):
    """Deterministic cases, a quarter each on the well (k=0.4), surface 5, cone and bump.

    All cases on one surface share one t1, so that each surface is one batched solve.
    Well / surface 5: start at rho in [1, 3] with angular momentum L = rho^2 phidot in
    [0, 0.42]; below L ~ 0.25 the sphere lifts off on its first fall to the centre, above it
    passes the pericentre ("end"); t1 is 1.5 radial free-fall times from rho = 3. Cone: no
    lift-off is possible; a third of the starts are radial and reach the axis. Bump: starts
    in the bowl with random radial speed; the fast ones jump off near the rim.
    """
    rng = np.random.default_rng(seed)
    sizes = [count // 4 + (i < count % 4) for i in range(4)]
    cases = []
    tau = 2.0 * math.pi
    for k, size in ((0.4, sizes[0]), (0.0, sizes[1])):
        t1 = 1.5 * 0.5 * math.pi * math.sqrt((1.0 + k) * 3.0**3 / 2.0)
        for _ in range(size):
            rho, rhodot, phi, ang = rng.uniform((1.0, -0.3, 0.0, 0.0), (3.0, 0.1, tau, 0.42))
            cases.append(_case(WELL, k, (), (rho, rhodot, phi, ang / rho**2), t1))
    for _ in range(sizes[2]):
        rho, rhodot, phi, frac = rng.uniform((0.5, -1.0, 0.0, 0.2), (3.0, 1.0, tau, 1.5))
        omega = math.sqrt(1.0 / (1.4 * rho))  # circular orbit rate on the cone
        if rng.uniform() < 1.0 / 3.0:
            frac = 0.0  # radial start: reaches the axis
        cases.append(_case(CONE, 0.4, (0.01, 0.01), (rho, rhodot, phi, frac * omega), 4.0))
    omega = math.sqrt(0.6 / 1.4)  # small-oscillation rate in the bump's bowl
    for _ in range(sizes[3]):
        rho, rhodot, phi, frac = rng.uniform((0.3, -1.5, 0.0, 0.0), (1.5, 1.5, tau, 1.2))
        cases.append(_case(BUMP, 0.4, (), (rho, rhodot, phi, frac * omega), tau / omega))
    return cases


if __name__ == "__main__":
    from collections import Counter

    start = time.perf_counter()
    stops = [first_stop(**case) for case in liftoff_cases(500)]
    print(Counter(stop.kind for stop in stops))
    print(f"hard case: {first_stop(**HARD_CASE)}")
    print(f"total {time.perf_counter() - start:.2f} s for {len(stops)} cases")

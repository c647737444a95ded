"""Independent Newton-Euler reference for a rubber ball rolling on a surface.

This module is a test-only oracle written WITHOUT the ``spherejax`` library: it
imports nothing from it and shares no code with it.  It derives the motion of a
ball of mass m, radius r >= 0 and inertia I = k m r^2 that rolls without
slipping on z = f(x, y) and never spins about the normal (omega . n = 0), using
Newton-Euler with explicit contact forces (not a Lagrangian), and integrates it
with sympy-generated derivatives and scipy's DOP853 in float64.

Derivation
----------
q = (x, y) is the contact point, p = (x, y, f), n = (-f_x, -f_y, 1)/|.| and the
centre is c(q) = p + r n(q).  Since d n / d q_i is orthogonal to n, the
columns of J = dc/dq are tangent: the centre moves on the offset surface,
whose normal is the same n.  Hence v_c = J qdot and

    a_c = J qddot + h,    h = sum_ij (d^2 c / dq_i dq_j) qdot_i qdot_j

(h needs third derivatives of f when r > 0; sympy supplies f's derivatives
and the chain rule for n = u/|u|, u = (-f_x, -f_y, 1), is applied in numpy).
Unknowns: qddot, N, F (F . n = 0).

Kinematics.  Write w = r omega (finite as r -> 0).  No slip gives
v_c = w x n and rubber gives w . n = 0, so w = n x v_c.  Nothing is divided by r.

Euler.  I domega/dt = k m r dw/dt = (-r n) x (N n + F) + tau n
= r(-n x F) + tau n.  Every term carries one factor r (the constraint torque
scales as tau = r tau'), so the equation is  k m dw/dt = -n x F + tau' n,
which also holds in the limit r = 0 (point mass with rotational energy
(1/2) k m |v_c|^2).  Crossing with n (n x (n x F) = -F for tangent F):

    F = k m n x d/dt(n x v_c)
      = k m [ndot (n.v_c) - v_c (n.ndot) + n (n.a_c) - a_c] = -k m P a_c,

with P = 1 - n n^T, using n . v_c = 0 and n . ndot = 0.  (tau' = -k m ndot.w.)

Newton.  m a_c = m g_vec + N n + F.  The tangential part gives
(1 + k) P a_c = P g_vec; since J^T P = J^T, projecting on the columns of J:

    (1 + k) J^T J qddot = J^T g_vec - (1 + k) J^T h          (2 x 2 solve)

and the normal part gives N = m (n . a_c - n . g_vec) = m (n . h + g n_z).
After solving, F = m a_c - m g_vec - N n (equal to -k m P g_vec / (1 + k)).
Energy (1/2) m (1 + k) |v_c|^2 + m g c_z is conserved: its rate is
m v_c . ((1 + k) P a_c - P g_vec) = 0.  J^T J is regular while r is below
the surface's smallest radius of curvature.
"""

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

_X, _Y = sp.symbols("x y", real=True)
_CACHE = {}


def _kinematics(height, radius):
    """Cached (c, n, J, h) as a function of (x, y, xdot, ydot) for f and r."""
    f = sp.sympify(height(_X, _Y))
    key = (sp.srepr(f), float(radius))
    if key in _CACHE:
        return _CACHE[key]
    r = float(radius)
    d1 = [sp.diff(f, v) for v in (_X, _Y)]
    d2 = [sp.diff(f, _X, 2), sp.diff(f, _X, _Y), sp.diff(f, _Y, 2)]
    d3 = (
        [sp.diff(f, *([_X] * (3 - j) + [_Y] * j)) for j in range(4)]
        if r > 0
        else [sp.Integer(0)] * 4
    )  # f_xxx, f_xxy, f_xyy, f_yyy
    fn = sp.lambdify((_X, _Y), [f] + d1 + d2 + d3, modules="numpy", cse=True)

    def kin(x, y, xd, yd):
        f0, fx, fy, fxx, fxy, fyy, a, b, c3, d = (float(v) for v in fn(x, y))
        H = np.array([[fxx, fxy], [fxy, fyy]])  # f_ij
        T = np.array([[[a, b], [b, c3]], [[b, c3], [c3, d]]])  # f_ijl
        u = np.array([-fx, -fy, 1.0])  # n = u / s
        s = np.sqrt(u @ u)
        n = u / s
        ui = np.zeros((2, 3))
        ui[:, :2] = -H  # d_i u
        uij = np.zeros((2, 2, 3))
        uij[:, :, :2] = -T  # d_i d_j u
        si = ui @ u / s
        sij = (ui @ ui.T + uij @ u) / s - np.outer(si, si) / s
        ni = ui / s - np.outer(si, u) / s**2
        nij = (
            uij / s
            - (
                ui[:, None, :] * si[None, :, None]
                + ui[None, :, :] * si[:, None, None]
                + sij[:, :, None] * u
            )
            / s**2
            + 2.0 * np.einsum("i,j,k->ijk", si, si, u) / s**3
        )
        pi = np.array([[1.0, 0.0, fx], [0.0, 1.0, fy]])  # d_i p
        J = (pi + r * ni).T  # 3 x 2, tangent
        qd = np.array([xd, yd])
        h = r * np.einsum("i,j,ijk->k", qd, qd, nij)
        h[2] += qd @ H @ qd  # d_i d_j p = f_ij e_z
        return np.array([x, y, f0]) + r * n, n, J, h

    _CACHE[key] = kin
    return kin


def _accel(kin, state, k, g):
    """Contact-point acceleration plus the pieces needed for forces."""
    x, xd, y, yd = state
    c, n, J, h = kin(x, y, xd, yd)
    gvec = np.array([0.0, 0.0, -g])
    A = (1.0 + k) * (J.T @ J)
    b = J.T @ gvec - (1.0 + k) * (J.T @ h)
    qdd = np.linalg.solve(A, b)
    return qdd, c, n, J, h, gvec


def reference_ball(height, y0, ts, *, radius=0.0, k=0.4, g=1.0, m=1.0):
    """Integrate the rubber ball on z = height(x, y) and sample it at ``ts``.

    height: callable taking sympy symbols (x, y) and returning a sympy
    expression f.  y0 = (x, xdot, y, ydot) of the contact point.  ts: 1-D
    increasing array starting at 0.  Returns a dict of numpy arrays:
    "states" (T, 4) as (x, xdot, y, ydot), "centre" (T, 3),
    "normal_force" (T,), "friction_force" (T,) = |F|, and "energy" (T,) =
    (1/2) m (1 + k) |v_c|^2 + m g c_z.
    """
    if radius < 0:
        raise ValueError("radius must be >= 0")
    ts = np.asarray(ts, dtype=float)
    if ts.ndim != 1 or ts[0] != 0.0 or np.any(np.diff(ts) <= 0):
        raise ValueError("ts must be 1-D, increasing and start at 0")
    kin = _kinematics(height, radius)

    def rhs(_t, s):
        qdd = _accel(kin, s, k, g)[0]
        return [s[1], qdd[0], s[3], qdd[1]]

    y0 = np.asarray(y0, dtype=float)
    if len(ts) == 1:
        states = y0[None, :]
    else:
        sol = solve_ivp(rhs, (0.0, ts[-1]), y0, method="DOP853", t_eval=ts, rtol=1e-12, atol=1e-13)
        if not sol.success:
            raise RuntimeError(sol.message)
        states = sol.y.T

    T = len(ts)
    centre = np.empty((T, 3))
    normal = np.empty(T)
    friction = np.empty(T)
    energy = np.empty(T)
    for i, s in enumerate(states):
        qdd, c, n, J, h, gvec = _accel(kin, s, k, g)
        v_c = J @ np.array([s[1], s[3]])
        a_c = J @ qdd + h
        N = m * (n @ a_c - n @ gvec)
        F = m * a_c - m * gvec - N * n
        centre[i] = c
        normal[i] = N
        friction[i] = np.linalg.norm(F)
        energy[i] = 0.5 * m * (1.0 + k) * (v_c @ v_c) + m * g * c[2]
    return {
        "states": np.array(states),
        "centre": centre,
        "normal_force": normal,
        "friction_force": friction,
        "energy": energy,
    }

"""Independent Newton-Euler reference for a marble ("classical rolling").

Test-only oracle in plain numpy/scipy/sympy; it imports nothing from ``spherejax``.
A ball (mass m, radius r >= 0, inertia k m r^2) rolls without slipping on the fixed
surface z = f(x, y) under gravity (0, 0, -g); spin about the contact normal is free.

Derivation (per unit mass, rho = R/m the contact force, Omega = r omega)
-------------------------------------------------------------------------
q = (x, y), p = (x, y, f), n = u/|u| with u = (-f_x, -f_y, 1), c = p + r n.
d n/d q_j = P (d u/d q_j)/|u|, P = 1 - n n^T, d u/d q_j = -(f_xj, f_yj, 0): tangent,
so the columns of J = dc/dq = dp/dq + r dn/dq span the tangent plane.
State y = (x, y, Omega_x, Omega_y, Omega_z).  Given y:
  * no slip (contact material point at rest): v = Omega x n, tangent;
  * qdot solves J qdot = v exactly (least squares; v lies in range(J));
  * ndot = (dn/dq) qdot.
Unknowns a = dv/dt, alpha = dOmega/dt, rho (9 numbers), 9 linear equations:
  Newton                     a - rho           = g_vec
  Euler  I domega/dt = (p - c) x R = -r n x R:  k alpha + n x rho = 0
  d/dt(v = Omega x n)        a + n x alpha     = Omega x ndot
Eliminating: (1 + 1/k) P rho + (n.rho) n = P(Omega x ndot - g_vec) + n.(...) n,
so the system is regular for every k > 0 (eigenvalues 1 and 1 + 1/k).  It is
solved as a 9x9 system; dy/dt = (qdot, alpha).  n . alpha = 0 follows, so
ds/dt = Omega . ndot for the spin s = Omega . n.  Energy
E/m = |v|^2/2 + k|Omega|^2/2 + g c_z has rate v.(a - g_vec) + k Omega.alpha
= v.rho - (Omega x n).rho = 0.  Needs r below the smallest radius of curvature.
"""

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp


def _surface(height):
    """Lambdified (f, grad f, Hessian f) of a sympy expression in symbols named x, y."""
    f = sp.sympify(height)
    names = {s.name: s for s in f.free_symbols}
    if set(names) - {"x", "y"}:
        raise ValueError(f"height may only depend on x, y, got {sorted(names)}")
    X, Y = names.get("x", sp.Symbol("x")), names.get("y", sp.Symbol("y"))
    grad = [sp.diff(f, X), sp.diff(f, Y)]
    hess = [[sp.diff(gi, X), sp.diff(gi, Y)] for gi in grad]
    fn = sp.lambdify((X, Y), [f, grad, hess], modules="numpy")

    def geom(x, y, r):
        f0, g1, h2 = fn(x, y)
        fx, fy = float(g1[0]), float(g1[1])
        H = np.array(h2, dtype=float).reshape(2, 2)
        u = np.array([-fx, -fy, 1.0])
        s = np.linalg.norm(u)
        n = u / s
        du = np.zeros((3, 2))
        du[:2, :] = -H  # d u / d q_j as columns
        dn = (np.eye(3) - np.outer(n, n)) @ du / s  # 3 x 2
        dp = np.array([[1.0, 0.0], [0.0, 1.0], [fx, fy]])
        c = np.array([x, y, float(f0)]) + r * n
        return c, n, dp + r * dn, dn

    return geom


def _cross_matrix(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _solve(geom, r, k, g, y):
    """From y = (x, y, Omega) return qdot, v, a, alpha, rho, c, n."""
    x, yy, Om = y[0], y[1], np.asarray(y[2:5], dtype=float)
    c, n, J, dn = geom(x, yy, r)
    v = np.cross(Om, n)
    qdot = np.linalg.lstsq(J, v, rcond=None)[0]
    ndot = dn @ qdot
    gvec = np.array([0.0, 0.0, -g])
    I3, Z, Nx = np.eye(3), np.zeros((3, 3)), _cross_matrix(n)
    A = np.block([[I3, Z, -I3], [Z, k * I3, Nx], [I3, Nx, Z]])  # unknowns (a, alpha, rho)
    b = np.concatenate([gvec, np.zeros(3), np.cross(Om, ndot)])
    sol = np.linalg.solve(A, b)
    return qdot, v, sol[:3], sol[3:6], sol[6:], c, n


def marble_reference(height, radius, k, g, state0, ts, *, rtol=1e-12, atol=1e-13):
    """height: sympy expression in sympy.Symbol('x'), sympy.Symbol('y');
    state0 = (x, xdot, y, ydot, spin): the contact point's horizontal coordinates and their
    rates, and spin = Omega.n = r omega.n at t = 0 (a speed).
    Integrate with scipy.integrate.solve_ivp (DOP853) from 0 to ts[-1], sampling at ts.
    Returns a dict of numpy arrays:
      'states': (len(ts), 5) = (x, xdot, y, ydot, spin) of the contact point, same layout as state0,
      'centre': (len(ts), 3), the centre c,
      'energy': (len(ts),), E/m = |v|^2/2 + k |Omega|^2/2 + g c_z,
      'normal_force': (len(ts),), R.n / m (the physical normal force per unit mass),
      'friction': (len(ts), 3), the tangential part of R / m,
      'status': the solve_ivp status.
    Extra diagnostics: 'omega' (len(ts), 3) = Omega, 'velocity' (len(ts), 3) = J qdot = dc/dt."""
    r, k, g = float(radius), float(k), float(g)
    if r < 0 or k <= 0:
        raise ValueError("need radius >= 0 and k > 0")
    ts = np.asarray(ts, dtype=float)
    geom = _surface(height)
    x0, xd0, y0, yd0, s0 = (float(v) for v in state0)
    _, n0, J0, _ = geom(x0, y0, r)
    v0 = J0 @ np.array([xd0, yd0])
    Om0 = np.cross(n0, v0) + s0 * n0
    assert np.allclose(np.cross(Om0, n0), v0, rtol=1e-12, atol=1e-14)

    def rhs(_t, y):
        qdot, _, _, alpha, _, _, _ = _solve(geom, r, k, g, y)
        return np.concatenate([qdot, alpha])

    yinit = np.array([x0, y0, *Om0])
    if ts[-1] > 0:
        sol = solve_ivp(rhs, (0.0, ts[-1]), yinit, method="DOP853", t_eval=ts, rtol=rtol, atol=atol)
        Y, status = sol.y.T, sol.status
    else:
        Y, status = np.tile(yinit, (len(ts), 1)), 0
    out = {
        key: []
        for key in ("states", "centre", "energy", "normal_force", "friction", "omega", "velocity")
    }
    for y in Y:
        qdot, v, _, _, rho, c, n = _solve(geom, r, k, g, y)
        Om = y[2:5]
        N = rho @ n
        out["states"].append([y[0], qdot[0], y[1], qdot[1], Om @ n])
        out["centre"].append(c)
        out["energy"].append(0.5 * v @ v + 0.5 * k * Om @ Om + g * c[2])
        out["normal_force"].append(N)
        out["friction"].append(rho - N * n)
        out["omega"].append(Om)
        out["velocity"].append(geom(y[0], y[1], r)[2] @ qdot)
    out = {key: np.array(val) for key, val in out.items()}
    out["status"] = status
    return out


if __name__ == "__main__":
    x, y = sp.Symbol("x"), sp.Symbol("y")
    ts = np.linspace(0.0, 5.0, 201)
    f = 0.3 * x**2 - 0.2 * y**2 + 0.1 * x * y**2
    geom = _surface(f)
    for r in (0.0, 0.05):  # dn/dq against central differences
        _, _, J, dn = geom(0.4, -0.3, r)
        e = 1e-6
        fd = np.stack(
            [
                (
                    geom(0.4 + e * (i == 0), -0.3 + e * (i == 1), r)[1]
                    - geom(0.4 - e * (i == 0), -0.3 - e * (i == 1), r)[1]
                )
                / (2 * e)
                for i in (0, 1)
            ],
            1,
        )
        assert np.abs(fd - dn).max() < 1e-8
    for r, spin in ((0.0, 0.0), (0.05, 0.0), (0.05, 0.3)):
        res = marble_reference(f, r, 0.4, 1.0, (0.4, 0.1, -0.3, 0.5, spin), ts)
        assert res["status"] == 0
        drift = np.abs(res["energy"] - res["energy"][0]).max()
        slip, vn = 0.0, 0.0
        for st, Om, vel in zip(res["states"], res["omega"], res["velocity"], strict=True):
            n = geom(st[0], st[2], r)[1]
            slip = max(slip, np.abs(vel - np.cross(Om, n)).max())
            vn = max(vn, abs(vel @ n))
        print(
            f"saddle r={r} spin0={spin}: energy drift {drift:.2e}, |v - Om x n| {slip:.2e}, "
            f"|v.n| {vn:.2e}, spin(T) {res['states'][-1, 4]:+.6f}, N in "
            f"[{res['normal_force'].min():.4f}, {res['normal_force'].max():.4f}]"
        )
        assert drift < 1e-10 and slip < 1e-12 and vn < 1e-12
    # inclined plane: spin stays 0, dv/dt = g sin(alpha)/(1+k) downhill
    a, b, k = 0.2, 0.1, 0.4
    sina = np.hypot(a, b) / np.sqrt(1 + a * a + b * b)
    for r in (0.0, 0.05):
        res = marble_reference(0.2 * x + 0.1 * y, r, k, 1.0, (0.1, 0.3, -0.2, -0.1, 0.0), ts)
        vel = res["velocity"]
        acc = (vel[1:] - vel[0]) / ts[1:, None]
        down = -np.array([a, b, a * a + b * b]) / np.linalg.norm([a, b, a * a + b * b])
        err_acc = np.abs(acc - sina / (1 + k) * down).max()
        err_spin = np.abs(res["states"][:, 4]).max()
        err_N = np.abs(res["normal_force"] - 1 / np.sqrt(1 + a * a + b * b)).max()
        print(
            f"plane r={r}: |a - g sin(alpha)/(1+k)| {err_acc:.2e}, max|spin| {err_spin:.2e}, "
            f"|N - g cos(alpha)| {err_N:.2e}"
        )
        assert err_acc < 1e-10 and err_spin < 1e-12 and err_N < 1e-12
    # spherical bowl: spin 0 stays 0
    Rb = 1.0
    for r in (0.0, 0.05):
        res = marble_reference(
            Rb - sp.sqrt(Rb**2 - x**2 - y**2), r, 0.4, 1.0, (0.3, 0.1, -0.2, 0.4, 0.0), ts
        )
        err_spin = np.abs(res["states"][:, 4]).max()
        drift = np.abs(res["energy"] - res["energy"][0]).max()
        print(f"bowl r={r}: max|spin| {err_spin:.2e}, energy drift {drift:.2e}")
        assert res["status"] == 0 and err_spin < 1e-11 and drift < 1e-10
    print("all marble reference self-checks passed")

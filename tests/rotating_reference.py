"""Independent Newton-Euler reference for a ball rolling on a rotating surface.

Test-only oracle in plain numpy/scipy/sympy; it imports nothing from ``spherejax``.
A ball (mass m = 1, radius r >= 0, inertia k m r^2) rolls without slipping on a surface
that turns rigidly about e_z at the constant rate W, under gravity g_vec = (0, 0, -g).

Derivation (lab frame, per unit mass, R the contact force, Om = r w)
-----------------------------------------------------------------------
Body coordinates X = x cos Wt + y sin Wt, Y = -x sin Wt + y cos Wt; the surface is
z = h(x, y, t) = f(X, Y).  q = (x, y) the lab contact, p = (x, y, h), u = (-h_x, -h_y, 1),
n = u/|u|, c = p + r n.  n(q, t) and its partials n_q, n_t come from sympy (t included),
so ndot = n_q qdot + n_t and pdot = p_q qdot + p_t, p_t = (0, 0, h_t).
  * no slip on the moving surface: v + w x (p - c) = W e_z x p, i.e.
        v = Om x n + W e_z x p.
    Since h_t = W (f_X Y - f_Y X) = W (y h_x - x h_y), n.v = W n.(e_z x p) = n_z h_t = n.c_t,
    so v - c_t is tangent and J qdot = v - c_t (J = c_q = p_q + r n_q, c_t = p_t + r n_t)
    is solved exactly by least squares.
  * Unknowns a = dv/dt, al = dOm/dt, R, and for "rubber" s = tau_n / r:
        Newton                  a - R              = g_vec
        Euler (k r^2 dw = -r n x R + tau_n n):  k al + n x R - s n = 0
        d/dt(no slip)           a + n x al         = Om x ndot + W e_z x pdot
        rubber, d/dt(Om.n = r W n_z):   n.al   = r W ndot_z - Om.ndot
    Eliminating gives (1 + 1/k) P R + (n.R) n = known (P = 1 - n n^T): regular for k > 0.
  * Marble: tau_n = 0, so n.al = 0 and d(Om.n)/dt = Om.ndot.
Integrated state (x, y, Om); initial Om = n x (v0 - W e_z x p) + spin n, v0 = J qdot0 + c_t.
Conserved: W = 0: E = |v|^2/2 + k|Om|^2/2 + g c_z.  W != 0: dE/dt = R.(W e_z x p) + tau_n n.w
and dL_z/dt = e_z.(p x R) + tau_n n_z, so E - W L_z is conserved (tau_n (w - W e_z).n = 0 in
both models).  Up to the constant k r^2 W^2/2 this is the Jacobi integral
  (1/2)|v - W e_z x c|^2 + (k/2)|Om - r W e_z|^2 + g c_z - (W^2/2)(c_x^2 + c_y^2).
Flat turntable: a = (k/(1+k)) W e_z x v, a circle at rate kW/(1+k), radius |v|(1+k)/(kW).
"""

import numpy as np
import sympy as sp
from scipy.integrate import solve_ivp

EZ = np.array([0.0, 0.0, 1.0])


def _skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _surface(height, omega):
    """geom(x, y, t) -> (p, n, p_q, n_q, p_t, n_t) for the rotating surface z = f(X, Y)."""
    f = sp.sympify(height)
    names = {s.name: s for s in f.free_symbols}
    if set(names) - {"x", "y"}:
        raise ValueError(f"height may only depend on x, y, got {sorted(names)}")
    x, y, t = sp.symbols("x_lab y_lab t_lab", real=True)
    cw, sw = sp.cos(omega * t), sp.sin(omega * t)
    sub = {names.get("x", sp.Symbol("x")): x * cw + y * sw}
    sub[names.get("y", sp.Symbol("y"))] = -x * sw + y * cw
    h = f.subs(sub, simultaneous=True)
    u = sp.Matrix([-sp.diff(h, x), -sp.diff(h, y), 1])
    n = u / sp.sqrt(u.dot(u))
    out = [h, sp.diff(h, x), sp.diff(h, y), sp.diff(h, t), list(n)]
    out += [list(sp.diff(n, v)) for v in (x, y, t)]
    fn = sp.lambdify((x, y, t), out, modules="numpy", cse=True)

    def geom(xv, yv, tv):
        h0, hx, hy, ht, n0, nx, ny, nt = fn(xv, yv, tv)
        p = np.array([xv, yv, float(h0)])
        p_q = np.array([[1.0, 0.0], [0.0, 1.0], [float(hx), float(hy)]])
        n_q = np.column_stack([np.array(nx, dtype=float), np.array(ny, dtype=float)])
        p_t = np.array([0.0, 0.0, float(ht)])
        return p, np.array(n0, dtype=float), p_q, n_q, p_t, np.array(nt, dtype=float)

    return geom


def _kinematics(geom, r, omega, t, q, Om):
    p, n, p_q, n_q, p_t, n_t = geom(q[0], q[1], t)
    J, c_t = p_q + r * n_q, p_t + r * n_t
    v = np.cross(Om, n) + omega * np.cross(EZ, p)
    qdot = np.linalg.lstsq(J, v - c_t, rcond=None)[0]
    pdot, ndot = p_q @ qdot + p_t, n_q @ qdot + n_t
    return dict(p=p, n=n, c=p + r * n, v=v, qdot=qdot, pdot=pdot, ndot=ndot)


def _dynamics(kin, Om, r, k, g, omega, rubber):
    n, ndot = kin["n"], kin["ndot"]
    N = 10 if rubber else 9
    A, b = np.zeros((N, N)), np.zeros(N)
    I3 = np.eye(3)
    A[0:3, 0:3], A[0:3, 6:9], b[0:3] = I3, -I3, (0.0, 0.0, -g)  # Newton
    A[3:6, 3:6], A[3:6, 6:9] = k * I3, _skew(n)  # Euler
    A[6:9, 0:3], A[6:9, 3:6] = I3, _skew(n)  # d/dt no slip
    b[6:9] = np.cross(Om, ndot) + omega * np.cross(EZ, kin["pdot"])
    if rubber:
        A[3:6, 9] = -n
        A[9, 3:6] = n
        b[9] = r * omega * ndot[2] - Om @ ndot
    sol = np.linalg.solve(A, b)
    return sol[3:6], sol[6:9]  # dOm/dt, R


def rotating_reference(
    height, radius, k, g, omega, state0, ts, *, rolling="marble", rtol=1e-12, atol=1e-13
) -> dict:
    """Integrate the ball on the surface z = f(X, Y) turning at rate ``omega`` about e_z.

    state0 = (x, xdot, y, ydot, spin) in the lab at t = 0, spin = Om . n (for "rubber" the
    spin is forced to r W n_z; a fifth entry is ignored).  Returns numpy arrays sampled at ts.
    """
    if rolling not in ("marble", "rubber"):
        raise ValueError(f"rolling must be 'marble' or 'rubber', got {rolling!r}")
    rubber = rolling == "rubber"
    r, k, g, W = float(radius), float(k), float(g), float(omega)
    geom = _surface(height, W)
    ts = np.asarray(ts, dtype=float)
    x0, xd0, y0, yd0 = (float(s) for s in state0[:4])
    p, n, p_q, n_q, p_t, n_t = geom(x0, y0, 0.0)
    v0 = (p_q + r * n_q) @ np.array([xd0, yd0]) + p_t + r * n_t
    spin = r * W * n[2] if rubber else float(state0[4])
    Om0 = np.cross(n, v0 - W * np.cross(EZ, p)) + spin * n

    def rhs(t, s):
        kin = _kinematics(geom, r, W, t, s[:2], s[2:])
        al, _ = _dynamics(kin, s[2:], r, k, g, W, rubber)
        return np.concatenate([kin["qdot"], al])

    s0 = np.concatenate([[x0, y0], Om0])
    if ts[-1] > 0:
        sol = solve_ivp(rhs, (0.0, ts[-1]), s0, "DOP853", t_eval=ts, rtol=rtol, atol=atol)
        Y, status = sol.y.T, sol.status
    else:
        Y, status = np.tile(s0, (len(ts), 1)), 0
    m = len(Y)
    out = {key: np.zeros((m, 3)) for key in ("centre", "velocity", "friction")}
    out.update({key: np.zeros(m) for key in ("energy", "jacobi", "normal_force")})
    out["states"] = np.zeros((m, 5))
    for i, (t, s) in enumerate(zip(ts[:m], Y, strict=True)):
        Om = s[2:]
        kin = _kinematics(geom, r, W, t, s[:2], Om)
        _, R = _dynamics(kin, Om, r, k, g, W, rubber)
        n, c, v = kin["n"], kin["c"], kin["v"]
        out["states"][i] = (s[0], kin["qdot"][0], s[1], kin["qdot"][1], Om @ n)
        out["centre"][i], out["velocity"][i] = c, v
        out["energy"][i] = 0.5 * v @ v + 0.5 * k * Om @ Om + g * c[2]
        vr, Or = v - W * np.cross(EZ, c), Om - r * W * EZ
        out["jacobi"][i] = (
            0.5 * vr @ vr + 0.5 * k * Or @ Or + g * c[2] - 0.5 * W**2 * (c[0] ** 2 + c[1] ** 2)
        )
        out["normal_force"][i] = R @ n
        out["friction"][i] = R - (R @ n) * n
    out["status"] = status
    return out


if __name__ == "__main__":
    X, Y = sp.symbols("x y")
    land = 0.3 * X**2 - 0.2 * Y**2 + 0.1 * X * Y**2
    s0, T = (0.4, 0.1, -0.1, 0.3, 0.2), np.linspace(0.0, 4.0, 81)
    for model in ("marble", "rubber"):
        e = rotating_reference(land, 0.05, 0.4, 1.0, 0.0, s0, T, rolling=model)["energy"]
        print(f"(1) W=0 {model}: energy drift {np.ptp(e):.2e}")
        for r in (0.0, 0.05):
            o = rotating_reference(land, r, 0.4, 1.0, 0.7, s0, T, rolling=model)
            print(
                f"(2) W=0.7 {model} r={r}: jacobi drift {np.ptp(o['jacobi']):.2e}, "
                f"energy range {np.ptp(o['energy']):.2e}, max|q| {np.abs(o['states']).max():.2f}"
            )
        k, W, r, v0 = 0.4, 1.0, 0.1, np.array([0.3, -0.2])
        T2 = np.linspace(0.0, 20.0, 201)
        o = rotating_reference(
            0 * X, r, k, 9.81, W, (0.5, v0[0], 0.2, v0[1], 0.0), T2, rolling=model
        )
        c, v = o["centre"], o["velocity"]
        w_orb = k * W / (1 + k)
        ctr = c[0, :2] + np.array([-v0[1], v0[0]]) / w_orb
        d = c[:, :2] - ctr
        ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
        rad = np.linalg.norm(v0) * (1 + k) / (k * W)
        print(
            f"(3) turntable {model}: radius err {np.abs(np.hypot(*d.T) - rad).max():.2e}, "
            f"rate err {np.abs(ang - ang[0] - w_orb * T2).max():.2e}, "
            f"|c_z - r| {np.abs(c[:, 2] - r).max():.2e}"
        )
    geom, q, Om, t, eps = (
        _surface(land, 0.7),
        np.array([0.4, -0.3]),
        np.array([0.2, -0.1, 0.3]),
        0.9,
        1e-5,
    )
    kin = _kinematics(geom, 0.05, 0.7, t, q, Om)
    n_p = geom(*(q + eps * kin["qdot"]), t + eps)[1]
    n_m = geom(*(q - eps * kin["qdot"]), t - eps)[1]
    print(f"(4) dn/dt vs central FD: {np.abs((n_p - n_m) / (2 * eps) - kin['ndot']).max():.2e}")

"""Independent oracles for the tests: the paper's closed-form equations of motion, in NumPy.

`closed_form_vector_field` transcribes eqs. (21)-(22) (frictionless) and (50)-(51) (air drag) for
z = a (rho - h)**n with the hand-derived slope f' = a n (rho - h)**(n-1) and
f' f'' = a^2 n^2 (n - 1) (rho - h)**(2n - 3). `xp` picks the array module (NumPy by default; the
benchmark passes jax.numpy to time a hand-written field in the same solver).
"""

import numpy as np

# The paper's six surfaces (a, h, n), Fig. 3.
SURFACES = (
    (1.0, 0.0, 1.0),
    (1.0, 0.0, 0.5),
    (1.0, 2.0, 2.0),
    (0.2, 1.8, 3.0),
    (-1.0, 0.0, -1.0),
    (-0.1, 0.08, -1 / 3),
)


def closed_form_vector_field(y, a, h, n, k, g, m=1.0, coeffs=(), xp=np):
    """dy/dt for y = (rho, rhodot, phi, phidot) from eqs. (21)-(22) or (50)-(51)."""
    rho, rhodot, phidot = y[0], y[1], y[3]
    x = rho - h
    slope = a * n * xp.power(x, n - 1)
    slope_curv = a**2 * n**2 * (n - 1) * xp.power(x, 2 * n - 3)
    metric = 1 + slope**2
    speed = xp.sqrt(metric * rhodot**2 + rho**2 * phidot**2)
    damping = sum(c * speed ** (j - 1) for j, c in enumerate(coeffs, start=1)) / (m * (1 + k))
    rhoddot = (
        -slope_curv * rhodot**2 + rho * phidot**2 - g * slope / (1 + k) - damping * metric * rhodot
    ) / metric
    phiddot = -2 * rhodot * phidot / rho - damping * phidot
    return xp.stack([rhodot, rhoddot, phidot, phiddot])


def closed_form_energy(y, a, h, n, k, g, m=1.0):
    """E = m (1 + k) |v|^2 / 2 + m g a (rho - h)**n, eqs. (9), (11), (12)."""
    rho, rhodot, phidot = y[..., 0], y[..., 1], y[..., 3]
    x = rho - h
    slope = a * n * np.power(x, n - 1)
    speed2 = (1 + slope**2) * rhodot**2 + rho**2 * phidot**2
    return 0.5 * m * (1 + k) * speed2 + m * g * a * np.power(x, n)


def relative_error(actual, expected):
    actual, expected = np.asarray(actual), np.asarray(expected)
    return np.max(np.abs(actual - expected) / np.maximum(np.abs(expected), 1e-300))


def scipy_event_time(y0, t1, event, a, h, n, k, g, coeffs=(), rtol=1e-13, atol=1e-15):
    """The first root of `event(t, y)` along the closed-form solution (scipy DOP853, float64)."""
    from scipy.integrate import solve_ivp

    def terminal(t, y):
        return event(t, y)

    terminal.terminal = True
    sol = solve_ivp(
        lambda t, y: closed_form_vector_field(y, a, h, n, k, g, coeffs=coeffs),
        (0.0, t1),
        np.asarray(y0, dtype=float),
        method="DOP853",
        events=terminal,
        rtol=rtol,
        atol=atol,
    )
    assert sol.success and sol.t_events[0].size, sol.message
    return sol.t_events[0][0]


def scipy_reference(y0, t_eval, a, h, n, k, g, coeffs=(), rtol=1e-13, atol=1e-15):
    """The closed-form field integrated by scipy's DOP853 in float64."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(
        lambda t, y: closed_form_vector_field(y, a, h, n, k, g, coeffs=coeffs),
        (t_eval[0], t_eval[-1]),
        np.asarray(y0, dtype=float),
        method="DOP853",
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
    )
    assert sol.success, sol.message
    return sol.y.T


def closed_form_contact(y, a, h, n, k, g, m=1.0, coeffs=()):
    """(N, eq. 61 as printed, |f|) by Newton in space, from the closed-form accelerations.

    The acceleration in cylindrical components, a_rho = rhoddot - rho phidot^2,
    a_phi = rho phiddot + 2 rhodot phidot, a_z = f' rhoddot + f'' rhodot^2, against the upward
    normal n = (-f' e_rho + e_z) / sqrt(1 + f'^2): N = m (a.n + g n_z), |f| = k m |a - (a.n) n|.
    Eq. (61) is the paper's printed form, -(m (1+k)(rhoddot - phidot^2 rho) + psi rhodot)
    sqrt(1 + f'^2) / f' (the OCR drops the leading minus of eq. 60), singular where f' = 0.
    """
    rho, rhodot, phidot = y[0], y[1], y[3]
    _, rhoddot, _, phiddot = closed_form_vector_field(y, a, h, n, k, g, m, coeffs)
    x = rho - h
    slope = a * n * np.power(x, n - 1)
    curv = a * n * (n - 1) * np.power(x, n - 2)
    root = np.sqrt(1 + slope**2)
    accel = np.array([rhoddot - rho * phidot**2, rho * phiddot + 2 * rhodot * phidot, 0.0])
    accel[2] = slope * rhoddot + curv * rhodot**2
    normal = np.array([-slope, 0.0, 1.0]) / root
    a_normal = accel @ normal
    normal_force = m * (a_normal + g * normal[2])
    speed = np.sqrt(root**2 * rhodot**2 + rho**2 * phidot**2)
    psi = sum(c * speed ** (j - 1) for j, c in enumerate(coeffs, start=1))
    paper = -(m * (1 + k) * (rhoddot - phidot**2 * rho) + psi * rhodot) * root / slope
    friction = k * m * np.linalg.norm(accel - a_normal * normal)
    return normal_force, paper, friction


def bowl_grid(half_width=1.5, num=7, a=0.5):
    """(x, y, z) of the bowl z = a (x^2 + y^2) / 2 sampled on a num x num grid over
    [-half_width, half_width]^2, z[i, j] at (x[i], y[j]): a small height map for GridSurface."""
    x = np.linspace(-half_width, half_width, num)
    grid_x, grid_y = np.meshgrid(x, x, indexing="ij")
    return x, x.copy(), 0.5 * a * (grid_x**2 + grid_y**2)

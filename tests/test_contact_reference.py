"""The contact reference (tests/contact_reference.py) against closed forms and other references.

numpy/scipy only: nothing here compiles.  The closed forms are derived in docs/contact-modes.md.
"""

import numpy as np
import pytest
import sympy as sp
from ball_reference import reference_ball
from contact_reference import FLYING, GRIP, IMPACT, LIFTOFF, ROLLING, SLIDING, SLIP, simulate
from marble_reference import marble_reference

R, K, G = 0.1, 0.4, 1.0


def plane(slope=0.0):
    """z = -slope x: the height, its gradient and Hessian."""
    return (
        lambda x, y: -slope * x,
        lambda x, y: np.array([-slope, 0.0]),
        lambda x, y: np.zeros((2, 2)),
    )


def landscape(a, b, c, d):
    """z = a (x^2 + y^2) / 2 + b cos(c x) cos(d y), not axisymmetric."""

    def f(x, y):
        return a * (x * x + y * y) / 2 + b * np.cos(c * x) * np.cos(d * y)

    def grad(x, y):
        return np.array(
            [
                a * x - b * c * np.sin(c * x) * np.cos(d * y),
                a * y - b * d * np.cos(c * x) * np.sin(d * y),
            ]
        )

    def hess(x, y):
        cc, ss = np.cos(c * x) * np.cos(d * y), np.sin(c * x) * np.sin(d * y)
        return np.array(
            [[a - b * c * c * cc, b * c * d * ss], [b * c * d * ss, a - b * d * d * cc]]
        )

    return f, grad, hess


CYLINDER = (  # z = sqrt(1 - x^2), a crest along y
    lambda x, y: np.sqrt(1.0 - x * x),
    lambda x, y: np.array([-x / np.sqrt(1.0 - x * x), 0.0]),
    lambda x, y: np.array([[-1.0 / (1.0 - x * x) ** 1.5, 0.0], [0.0, 0.0]]),
)
HILLS = landscape(0.08, 0.25, 1.5, 1.0)  # a hill at the origin in a bowl: every transition


def rolling_start(surface, x, y, vx, vy):
    """A rolling state over the contact point (x, y) with horizontal velocity (vx, vy)."""
    f, grad, _ = surface
    gx, gy = grad(x, y)
    n = np.array([-gx, -gy, 1.0]) / np.sqrt(1.0 + gx * gx + gy * gy)
    v = np.array([vx, vy, gx * vx + gy * vy])
    v -= (v @ n) * n
    return np.concatenate([np.array([x, y, f(x, y)]) + R * n, v, np.cross(n, v) / R])


def kinds(result):
    return [(ev.kind, ev.mode_after) for ev in result.events]


def test_billiard_ball_grips_then_rolls():
    v0, mu_k = 1.3, 0.3
    res = simulate(*plane(), [0, 0, R, v0, 0, 0, 0, 0, 0], 2.0, radius=R, k=K, mu_s=0.5, mu_k=mu_k)
    t_star = K * v0 / ((1 + K) * mu_k * G)
    assert kinds(res) == [(GRIP, ROLLING)]
    (grip,) = res.events
    np.testing.assert_allclose(grip.t, t_star, rtol=1e-12)
    np.testing.assert_allclose(grip.y_after[3], v0 / (1 + K), rtol=1e-12)
    np.testing.assert_allclose(grip.y_after[9], v0**2 * K / (2 * (1 + K)), rtol=1e-10)
    np.testing.assert_allclose(res.y_end[3], v0 / (1 + K), rtol=1e-12)
    assert set(res.mode[res.t < t_star]) == {SLIDING} and set(res.mode[res.t > t_star]) == {ROLLING}


@pytest.mark.parametrize("rolling", ["marble", "rubber"])
def test_grip_keeps_the_marble_spin_about_the_normal_and_stops_the_rubber_one(rolling):
    v0, mu_k, spin = 1.0, 0.3, 2.0
    start = [0, 0, R, v0, 0, 0, 0, 0, spin]
    res = simulate(*plane(), start, 1.2, radius=R, k=K, mu_s=0.5, mu_k=mu_k, rolling=rolling,
                   num_points=3)  # fmt: skip
    (grip,) = res.events
    np.testing.assert_allclose(grip.t, K * v0 / ((1 + K) * mu_k * G), rtol=1e-12)
    kept = spin if rolling == "marble" else 0.0
    np.testing.assert_allclose(res.y_end[8], kept, atol=1e-14)
    spin_lost = K * R**2 * (spin**2 - kept**2) / 2  # m = 1
    np.testing.assert_allclose(res.lost_end, v0**2 * K / (2 * (1 + K)) + spin_lost, rtol=1e-10)


def test_a_start_on_a_crest_faster_than_gravity_can_hold_flies():
    rho = 1.0 + R
    v0 = 1.2 * np.sqrt(G * rho)  # N = m (g - v0^2 / rho) < 0 at the top
    res = simulate(*CYLINDER, [0, 0, rho, v0, 0, 0, 0, v0 / R, 0], 0.5, radius=R, k=K, num_points=5)
    assert res.events == [] and set(res.mode) == {FLYING}
    np.testing.assert_allclose(res.y_end[:3], [v0 * 0.5, 0, rho - G * 0.125], rtol=1e-12)


@pytest.mark.parametrize("e", [0.0, 0.5])
def test_dropped_ball_bounces_then_rests(e):
    h, landing = 0.5, 0.05
    res = simulate(*plane(), [0, 0, R + h, 0, 0, 0, 0, 0, 0], 6.0, radius=R, k=K, mu_s=0.5, e=e,
                   landing_speed=landing)  # fmt: skip
    t1 = np.sqrt(2 * h / G)
    n_bounces = 0  # rebounds faster than the landing speed: e^n g t1 > landing
    while e ** (n_bounces + 1) * G * t1 > landing:
        n_bounces += 1
    expected = [t1 * (1 + 2 * sum(e**j for j in range(1, n + 1))) for n in range(n_bounces + 1)]
    assert kinds(res) == [(IMPACT, FLYING)] * n_bounces + [(IMPACT, ROLLING)]
    np.testing.assert_allclose([ev.t for ev in res.events], expected, rtol=1e-12)
    rest = res.events[-1].t
    bound = t1 * (1 + e) / (1 - e)
    assert bound - 2 * landing / (G * (1 - e)) - 1e-12 <= rest <= bound + 1e-12
    np.testing.assert_allclose(res.y_end, [0, 0, R, 0, 0, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(res.lost_end, G * h, rtol=1e-12)  # all of it, m = 1


@pytest.mark.parametrize("rolling", ["marble", "rubber"])
@pytest.mark.parametrize("ratio", [0.98, 1.02])
def test_incline_rolls_below_the_critical_angle_and_slides_above(rolling, ratio):
    mu_s, mu_k, T = 0.2, 0.15, 1.5
    theta = np.arctan(ratio * mu_s * (1 + K) / K)
    start = np.array([0, 0, R / np.cos(theta), 0, 0, 0, 0, 0, 0])
    res = simulate(*plane(np.tan(theta)), start, T, radius=R, k=K, mu_s=mu_s, mu_k=mu_k,
                   rolling=rolling, num_points=3)  # fmt: skip
    s, c = np.sin(theta), np.cos(theta)
    if ratio < 1:
        accel, spin = G * s / (1 + K), G * s / (1 + K) * T / R
    else:
        accel, spin = G * (s - mu_k * c), mu_k * G * c * T / (K * R)
    assert res.events == [] and set(res.mode) == {ROLLING if ratio < 1 else SLIDING}
    down = accel * T**2 / 2
    np.testing.assert_allclose(res.y_end[:3] - start[:3], down * np.array([c, 0, -s]), atol=1e-11)
    np.testing.assert_allclose(res.y_end[3:6], accel * T * np.array([c, 0, -s]), atol=1e-11)
    np.testing.assert_allclose(res.y_end[6:9], [0, spin, 0], atol=1e-10)


def impact_closed_form(v, w, e, mu_s, mu_k):
    """Post-impact (v, w) on the plane z = 0 for a ball arriving with v (v_z < 0) and w."""
    jn = (1 + e) * -v[2]
    slip = np.array([v[0] - R * w[1], v[1] + R * w[0]])
    jt = -K * slip / (1 + K)
    if np.linalg.norm(jt) > mu_s * jn:
        jt = -mu_k * jn * slip / np.linalg.norm(slip)
    v_after = np.array([v[0] + jt[0], v[1] + jt[1], -e * v[2]])
    w_after = w + np.array([jt[1], -jt[0], 0.0]) / (K * R)
    return v_after, w_after, np.linalg.norm(slip) * K / (1 + K) <= mu_s * jn


@pytest.mark.parametrize("spin", [2.0, 40.0])
def test_oblique_impact_with_spin(spin):
    e, mu_s, mu_k, h = 0.6, 0.3, 0.2, 0.2
    start = np.array([0, 0, R + h, 0.5, -0.2, -0.3, 0.4 * spin, spin, 0.3])
    res = simulate(*plane(), start, 0.5, radius=R, k=K, mu_s=mu_s, mu_k=mu_k, e=e, max_events=1)
    vz = -np.sqrt(0.3**2 + 2 * G * h)
    v_after, w_after, stick = impact_closed_form(
        np.array([0.5, -0.2, vz]), start[6:9], e, mu_s, mu_k
    )
    assert stick == (spin < 10)  # both regimes are exercised
    (impact,) = res.events
    assert (impact.kind, impact.mode_after) == (IMPACT, FLYING)
    np.testing.assert_allclose(impact.t, (0.3 + vz) / -G, rtol=1e-12)
    np.testing.assert_allclose(impact.y_after[3:6], v_after, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(impact.y_after[6:9], w_after, rtol=1e-12, atol=1e-13)


def test_lift_off_from_a_cylinder_where_the_normal_force_vanishes():
    v0, rho = 0.3, 1.0 + R  # the centre moves on a circle of radius rho
    start = np.array([0, 0, rho, v0, 0, 0, 0, v0 / R, 0])
    res = simulate(*CYLINDER, start, 10.0, radius=R, k=K, max_events=1)
    cos_phi = (2 + (1 + K) * v0**2 / (G * rho)) / (3 + K)  # energy and N = 0
    (liftoff,) = res.events
    assert (liftoff.kind, liftoff.mode_after) == (LIFTOFF, FLYING)
    c = liftoff.y_after
    np.testing.assert_allclose(
        c[[0, 2]], rho * np.array([np.sqrt(1 - cos_phi**2), cos_phi]), rtol=1e-10
    )
    np.testing.assert_allclose(c[3:6] @ c[3:6], G * rho * cos_phi, rtol=1e-10)


def test_event_time_derivatives_by_finite_differences():
    v0, mu_k, h, dx = 1.0, 0.3, 0.5, 1e-5

    def t_star(mu):
        start = [0, 0, R, v0, 0, 0, 0, 0, 0]
        return (
            simulate(*plane(), start, 1.5, radius=R, k=K, mu_s=0.5, mu_k=mu, num_points=2)
            .events[0]
            .t
        )

    def t_impact(gap):
        start = [0, 0, R + gap, 0, 0, 0, 0, 0, 0]
        return simulate(*plane(), start, 1.5, radius=R, k=K, max_events=1, num_points=2).events[0].t

    d_mu = (t_star(mu_k + dx) - t_star(mu_k - dx)) / (2 * dx)
    np.testing.assert_allclose(d_mu, -t_star(mu_k) / mu_k, rtol=1e-8)
    d_h = (t_impact(h + dx) - t_impact(h - dx)) / (2 * dx)
    np.testing.assert_allclose(d_h, 1 / (G * np.sqrt(2 * h / G)), rtol=1e-8)


@pytest.mark.parametrize("rolling", ["marble", "rubber"])
def test_rolling_with_unbounded_friction_matches_the_rolling_references(rolling):
    def height(x, y):
        return 0.3 * (x**2 + y**2) / 2 + 0.05 * sp.sin(2 * x) * sp.cos(y)

    x, y = sp.symbols("x y")
    f = height(x, y)
    surface = (
        sp.lambdify((x, y), f),
        sp.lambdify((x, y), [sp.diff(f, x), sp.diff(f, y)]),
        sp.lambdify((x, y), sp.hessian(f, (x, y)).tolist()),
    )
    rates = (0.8, 0.1, -0.3, 0.9, 0.0 if rolling == "rubber" else 0.07)  # contact x, xdot, y, ydot
    ts = np.linspace(0.0, 3.0, 7)
    marble = marble_reference(f, R, K, G, rates, ts)
    start = np.concatenate([marble["centre"][0], marble["velocity"][0], marble["omega"][0] / R])
    res = simulate(*surface, start, 3.0, radius=R, k=K, rolling=rolling, ts=ts)
    assert res.events == [] and set(res.mode) == {ROLLING}
    ref = marble if rolling == "marble" else reference_ball(height, rates[:4], ts, radius=R, k=K)
    np.testing.assert_allclose(res.y[:, :3], ref["centre"], atol=1e-10)
    np.testing.assert_allclose(res.energy + res.energy_lost, res.energy[0], rtol=1e-10)


def test_bad_input_is_a_value_error():
    start = [0, 0, R, 1, 0, 0, 0, 0, 0]
    with pytest.raises(ValueError, match="inside the surface"):
        simulate(*plane(), [0, 0, R / 2, 0, 0, 0, 0, 0, 0], 1.0, radius=R)
    with pytest.raises(ValueError, match="mu_k <= mu_s"):
        simulate(*plane(), start, 1.0, radius=R, mu_s=0.2, mu_k=0.3)
    with pytest.raises(ValueError, match=r"e must lie in \[0, 1\]"):
        simulate(*plane(), start, 1.0, radius=R, mu_s=0.2, e=1.5)


def hills_run(rolling="marble"):
    """Over the hill and into the bowl: slip, lift-off, bounces, a sliding landing and a grip."""
    start = rolling_start(HILLS, -2.5, 0.4, 2.0, 0.0)
    return simulate(*HILLS, start, 5.0, radius=R, k=K, mu_s=0.35, mu_k=0.25, e=0.5,
                    landing_speed=0.05, rolling=rolling, num_points=201)  # fmt: skip


def test_landscape_run_has_every_transition_and_balances_energy():
    res = hills_run()
    for ev in res.events:
        print(f"{ev.t:.12f} {ev.kind} -> {ev.mode_after}")
    assert kinds(res) == [
        (SLIP, SLIDING),
        (LIFTOFF, FLYING),
        (IMPACT, FLYING),
        (IMPACT, FLYING),
        (IMPACT, FLYING),
        (IMPACT, SLIDING),
        (GRIP, ROLLING),
    ]
    # rolling until the slip, each mode between its events
    edges = [0.0] + [ev.t for ev in res.events] + [res.t_end]
    for (t_a, t_b), mode in zip(
        zip(edges[:-1], edges[1:], strict=True),
        [ROLLING] + [ev.mode_after for ev in res.events],
        strict=True,
    ):
        assert set(res.mode[(res.t > t_a) & (res.t < t_b)]) <= {mode}
    total = res.energy + res.energy_lost
    np.testing.assert_allclose(total, total[0], rtol=1e-9)
    assert res.energy_lost[-1] > 0.1 * total[0]  # friction and impacts took a real share

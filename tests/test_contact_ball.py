"""sj.ContactBall against closed forms, RollingBall, and the independent Newton–Euler reference.

The closed forms are derived in docs/contact-modes.md; the reference (tests/contact_reference.py)
shares no code with the library. Every solve here uses one surface function and 201 samples, so
that the solves share their compiled programs.
"""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from contact_reference import simulate as reference
from scipy.optimize import brentq, minimize
from test_contact_reference import HILLS, hills_run, impact_closed_form, rolling_start

import spherejax as sj

R, K, G = 0.1, 0.4, 1.0
POINTS = 201
KINDS = {"slip": sj.ContactEvent.SLIP, "liftoff": sj.ContactEvent.LIFTOFF,
         "impact": sj.ContactEvent.IMPACT, "grip": sj.ContactEvent.GRIP}  # fmt: skip
MODES = {"rolling": sj.Mode.ROLLING, "sliding": sj.Mode.SLIDING, "flying": sj.Mode.FLYING}


def terrain(x, y, p):
    """z = p0 x + p1 (x^2 + y^2) / 2 + p2 cos(p3 x) cos(p4 y): planes, inclines and hills."""
    return p[0] * x + p[1] * (x * x + y * y) / 2 + p[2] * jnp.cos(p[3] * x) * jnp.cos(p[4] * y)


def surface(slope=0.0, bowl=0.0, hill=0.0, wx=1.0, wy=1.0):
    return sj.HeightField(terrain, params=jnp.array([slope, bowl, hill, wx, wy]))


PLANE = surface()
HILL_FIELD = surface(bowl=0.08, hill=0.25, wx=1.5, wy=1.0)  # the reference's HILLS


def ball(field=PLANE, **options):
    return sj.ContactBall(field, radius=R, k=K, g=G, **options)


def run(model, y0, t1, **options):
    return sj.simulate(model, jnp.asarray(y0, float), t1, num_points=POINTS, **options)


def events(traj):
    """[(t, kind, mode_after)] of the recorded transitions."""
    ev = traj.contact_events
    kept = np.asarray(ev.kind) >= 0
    return list(zip(np.asarray(ev.t)[kept], np.asarray(ev.kind)[kept],
                    np.asarray(ev.mode_after)[kept], strict=True))  # fmt: skip


def test_billiard_ball_slides_grips_then_rolls():
    v0, mu_k = 1.3, 0.3
    traj = run(ball(mu_static=0.5, mu_kinetic=mu_k), [0, 0, R, v0, 0, 0, 0, 0, 0], 3.0)
    t_star = K * v0 / ((1 + K) * mu_k * G)
    ((t, kind, after),) = events(traj)
    assert (kind, after) == (sj.ContactEvent.GRIP, sj.Mode.ROLLING)
    np.testing.assert_allclose(t, t_star, rtol=1e-10)
    np.testing.assert_allclose(traj.y_end[3], v0 / (1 + K), rtol=1e-10)
    np.testing.assert_allclose(traj.energy_lost[-1], v0**2 * K / (2 * (1 + K)), rtol=1e-10)
    mode = np.asarray(traj.mode)
    assert set(mode[traj.t < t_star]) == {sj.Mode.SLIDING}
    assert set(mode[traj.t > t_star]) == {sj.Mode.ROLLING}


@pytest.mark.parametrize("e", [0.0, 0.5])
def test_dropped_ball_bounces_then_rests(e):
    h, landing = 0.5, 0.05
    traj = run(ball(mu_static=0.5, restitution=e, landing_speed=landing),
               [0, 0, R + h, 0, 0, 0, 0, 0, 0], 6.0)  # fmt: skip
    t1 = np.sqrt(2 * h / G)
    bounces = 0  # rebounds faster than the landing speed
    while e ** (bounces + 1) * G * t1 > landing:
        bounces += 1
    expected = [t1 * (1 + 2 * sum(e**j for j in range(1, n + 1))) for n in range(bounces + 1)]
    got = events(traj)
    assert [(k, m) for _, k, m in got] == [(sj.ContactEvent.IMPACT, sj.Mode.FLYING)] * bounces + [
        (sj.ContactEvent.IMPACT, sj.Mode.ROLLING)
    ]
    np.testing.assert_allclose([t for t, _, _ in got], expected, rtol=1e-9)
    rest, bound = got[-1][0], t1 * (1 + e) / (1 - e)
    assert bound - 2 * landing / (G * (1 - e)) - 1e-9 <= rest <= bound + 1e-9
    np.testing.assert_allclose(traj.y_end, [0, 0, R, 0, 0, 0, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(traj.energy_lost[-1], G * h, rtol=1e-10)


def test_endless_bounces_stop_with_max_events():
    traj = run(ball(mu_static=0.5, restitution=0.9, landing_speed=0.0),
               [0, 0, R + 0.5, 0, 0, 0, 0, 0, 0], 30.0)  # fmt: skip
    assert traj.status == sj.Status.MAX_EVENTS
    assert len(events(traj)) == 64 and np.isnan(traj.ys[-1]).all()
    np.testing.assert_allclose(traj.t_end, events(traj)[-1][0])


def incline_grid(slope):
    """The plane z = slope x as a GridSurface: its spline (degree 5 on 7 points) reproduces it."""
    x = np.linspace(-1.5, 1.5, 7)
    return sj.GridSurface(x, x, slope * np.meshgrid(x, x, indexing="ij")[0])


@pytest.mark.parametrize(
    "ratio, height_map", [(0.95, surface), (1.05, surface), (1.05, incline_grid)]
)
def test_incline_rolls_below_the_critical_angle_and_slides_above(ratio, height_map):
    mu_s, mu_k, T = 0.2, 0.15, 1.5
    theta = np.arctan(ratio * mu_s * (1 + K) / K)
    start = np.array([0, 0, R / np.cos(theta), 0, 0, 0, 0, 0, 0])
    field = height_map(slope=-np.tan(theta))
    traj = run(ball(field, mu_static=mu_s, mu_kinetic=mu_k), start, T)
    s, c = np.sin(theta), np.cos(theta)
    if ratio < 1:
        accel, spin = G * s / (1 + K), G * s / (1 + K) * T / R
    else:
        accel, spin = G * (s - mu_k * c), mu_k * G * c * T / (K * R)
    assert events(traj) == []
    assert set(np.asarray(traj.mode)) == {sj.Mode.ROLLING if ratio < 1 else sj.Mode.SLIDING}
    down = accel * T**2 / 2 * np.array([c, 0, -s])
    np.testing.assert_allclose(traj.y_end[:3] - start[:3], down, atol=1e-10)
    np.testing.assert_allclose(traj.y_end[3:6], accel * T * np.array([c, 0, -s]), atol=1e-10)
    np.testing.assert_allclose(traj.y_end[6:9], [0, spin, 0], atol=1e-9)


@pytest.mark.parametrize("spin", [2.0, 40.0])
def test_oblique_impact_with_spin_sticks_or_slides(spin):
    e, mu_s, mu_k, h, T = 0.6, 0.3, 0.2, 0.21, 0.5
    start = np.array([0, 0, R + h, 0.5, -0.2, -0.3, 0.4 * spin, spin, 0.3])
    traj = run(ball(mu_static=mu_s, mu_kinetic=mu_k, restitution=e), start, T)
    vz = -np.sqrt(0.3**2 + 2 * G * h)
    v_after, w_after, stick = impact_closed_form(np.array([0.5, -0.2, vz]), start[6:9], e,
                                                  mu_s, mu_k)  # fmt: skip
    assert stick == (spin < 10)  # both regimes
    t_hit = (0.3 + vz) / -G
    (t, kind, after), *_ = events(traj)
    assert (kind, after) == (sj.ContactEvent.IMPACT, sj.Mode.FLYING)
    np.testing.assert_allclose(t, t_hit, rtol=1e-10)
    flight = np.asarray(traj.t) > t_hit
    later = np.argmax(flight)  # the first sample of the rebound's flight
    dt = float(traj.t[later] - t_hit)
    np.testing.assert_allclose(traj.ys[later, 3:6], v_after - [0, 0, G * dt], rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(traj.ys[later, 6:9], w_after, rtol=1e-9, atol=1e-9)


def _towards_the_hill(v0):
    """Rolling up the hill at the origin from x = -2.5, y = 0.4 at v0 along x (a RollingBall
    state): it lifts off on the way over."""
    return jnp.array([-2.5, v0, 0.4, 0.0, 0.0])


def test_lift_off_from_a_hill_is_rolling_balls_then_a_parabola_to_the_landing():
    rolling = sj.RollingBall(HILL_FIELD, K, G, radius=R, rolling="marble")
    contact = ball(HILL_FIELD)
    start = _towards_the_hill(2.0)
    roll = sj.simulate(rolling, start, 4.0, num_points=POINTS)
    assert roll.status == sj.Status.LIFTOFF
    traj = run(contact, contact.from_rolling(start), 4.0)
    (t_lift, kind, _), (t_land, land, _), *_ = events(traj)
    assert (kind, land) == (sj.ContactEvent.LIFTOFF, sj.ContactEvent.IMPACT)
    np.testing.assert_allclose(t_lift, roll.t_end, rtol=1e-9)
    np.testing.assert_allclose(traj.ys[traj.t < t_lift][:, :3], roll.position[traj.t < t_lift],
                               atol=1e-9)  # fmt: skip
    lift = np.asarray(contact.from_rolling(roll.y_end))
    in_flight = np.asarray((traj.t > t_lift) & (traj.t < t_land))
    dt = np.asarray(traj.t)[in_flight] - t_lift
    parabola = lift[:3] + np.outer(dt, lift[3:6]) - 0.5 * G * np.outer(dt**2, [0, 0, 1])
    np.testing.assert_allclose(np.asarray(traj.ys)[in_flight, :3], parabola, atol=1e-9)

    def distance(t):  # the ballistic centre's distance to the surface, minus the radius
        c = lift[:3] + lift[3:6] * (t - t_lift) - 0.5 * G * np.array([0, 0, 1]) * (t - t_lift) ** 2
        f = HILLS[0]
        nearest = minimize(lambda p: np.sum((c - [p[0], p[1], f(*p)]) ** 2), c[:2],
                           method="BFGS", options={"gtol": 1e-14})  # fmt: skip
        return np.sqrt(nearest.fun) - R

    grid = np.linspace(t_lift + 1e-3, t_land + 0.05, 200)
    first = next(t for t in grid if distance(t) < 0)
    np.testing.assert_allclose(t_land, brentq(distance, first - np.diff(grid)[0], first,
                                              xtol=1e-14), rtol=1e-8)  # fmt: skip


@pytest.mark.parametrize("rolling", ["marble", "rubber"])
def test_unbounded_friction_without_lift_off_is_rolling_balls_path(rolling):
    field = surface(bowl=0.3, hill=0.05, wx=2.0, wy=1.0)
    state = [0.8, 0.1, -0.3, 0.9] + ([0.07] if rolling == "marble" else [])
    roll = sj.simulate(sj.RollingBall(field, K, G, radius=R, rolling=rolling), jnp.array(state),
                       3.0, num_points=POINTS)  # fmt: skip
    contact = sj.ContactBall(field, radius=R, k=K, g=G, rolling=rolling)
    traj = run(contact, contact.from_rolling(jnp.array(state)), 3.0)
    assert roll.status == traj.status == sj.Status.SUCCESS and events(traj) == []
    assert set(np.asarray(traj.mode)) == {sj.Mode.ROLLING}
    np.testing.assert_allclose(traj.position, roll.position, atol=1e-9)
    np.testing.assert_allclose(traj.contact, roll.contact, atol=1e-9)
    np.testing.assert_allclose(traj.ys, contact.from_rolling(roll.ys), atol=1e-9)
    np.testing.assert_allclose(traj.normal_force, roll.normal_force, rtol=1e-8, atol=1e-10)


def test_every_transition_matches_the_independent_reference():
    ref = hills_run()
    model = ball(HILL_FIELD, mu_static=0.35, mu_kinetic=0.25, restitution=0.5,
                 landing_speed=0.05)  # fmt: skip
    start = rolling_start(HILLS, -2.5, 0.4, 2.0, 0.0)
    traj = sj.simulate(model, start, 5.0, ts=ref.t, rtol=1e-12, atol=1e-12)
    got = events(traj)
    assert [(k, m) for _, k, m in got] == [(KINDS[e.kind], MODES[e.mode_after]) for e in ref.events]
    np.testing.assert_allclose([t for t, _, _ in got], [e.t for e in ref.events], rtol=0, atol=1e-8)
    np.testing.assert_allclose(traj.ys, ref.y, atol=1e-8)
    np.testing.assert_array_equal(np.asarray(traj.mode), [MODES[m] for m in ref.mode])
    total = np.asarray(traj.energy + traj.energy_lost)
    np.testing.assert_allclose(total, total[0], rtol=1e-9)
    assert traj.energy_lost[-1] > 0.1 * total[0]


def test_rubber_grip_stops_the_spin_about_the_normal_and_counts_its_energy():
    v0, mu_k, spin = 1.0, 0.3, 2.0
    start = [0, 0, R, v0, 0, 0, 0, 0, spin]
    traj = run(ball(mu_static=0.5, mu_kinetic=mu_k, rolling="rubber"), start, 1.5)
    ref = reference(*_plane(), start, 1.5, radius=R, k=K, mu_s=0.5, mu_k=mu_k, rolling="rubber",
                    ts=np.asarray(traj.t))  # fmt: skip
    np.testing.assert_allclose(events(traj)[0][0], ref.events[0].t, atol=1e-10)
    np.testing.assert_allclose(traj.y_end[8], 0.0, atol=1e-12)
    spin_lost = K * R**2 * spin**2 / 2
    np.testing.assert_allclose(traj.energy_lost[-1], v0**2 * K / (2 * (1 + K)) + spin_lost,
                               rtol=1e-10)  # fmt: skip


def large_program(test):
    """For a test that compiles a ContactBall gradient (several GB while XLA compiles it): one
    worker runs them one after another, each from freed memory (conftest's `room_to_compile`)."""
    marked = pytest.mark.usefixtures("room_to_compile")(test)
    return pytest.mark.xdist_group("contact gradients")(marked)


def _plane():
    return (lambda x, y: 0.0, lambda x, y: np.zeros(2), lambda x, y: np.zeros((2, 2)))


@large_program
def test_event_times_are_differentiable():
    """d t1/d h = 1/(g t1) and d t*/d mu_k = -t*/mu_k, forward mode through simulate.

    A ball dropped from a gap h with speed v0 along x and no spin: the sliding impulse at the
    impact and the sliding after it stop the slip at t* = k v0 / ((1 + k) mu_k g) whatever h
    (docs/contact-modes.md), so one solve gives both event times."""
    h, v0, mu_k = 0.5, 0.8, 0.08

    def event_times(gap, mu):
        y0 = jnp.array([0, 0, R, v0, 0, 0, 0, 0, 0]).at[2].add(gap)
        model = ball(mu_static=0.1, mu_kinetic=mu)
        traj = run(model, y0, 4.0, adjoint=diffrax.ForwardMode(), rtol=1e-12, atol=1e-12)
        return traj.contact_events.t[:2]

    t1, t_star = np.sqrt(2 * h / G), K * v0 / ((1 + K) * mu_k * G)
    np.testing.assert_allclose(event_times(h, mu_k), [t1, t_star], rtol=1e-10)
    by_gap, by_mu = jax.jacfwd(event_times, argnums=(0, 1))(h, mu_k)
    np.testing.assert_allclose(by_gap, [1 / (G * t1), 0.0], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(by_mu, [0.0, -t_star / mu_k], rtol=1e-8, atol=1e-10)
    step = 1e-5
    for argnum, exact in ((0, by_gap), (1, by_mu)):
        up, down = [h, mu_k], [h, mu_k]
        up[argnum] += step
        down[argnum] -= step
        central = (np.asarray(event_times(*up)) - np.asarray(event_times(*down))) / (2 * step)
        np.testing.assert_allclose(central, exact, rtol=1e-6, atol=1e-7)


@large_program
def test_event_times_are_differentiable_in_reverse_mode():
    """d t1/d h = 1/(g t1) and d t*/d mu_k = -t*/mu_k by jax.grad through simulate (the default
    adjoint), and against central differences: the drop of `test_event_times_are_differentiable`,
    whose t1 does not depend on mu_k nor t* on h, so that one gradient of t1 + t* holds both."""
    h, v0, mu_k = 0.5, 0.8, 0.08

    def both_times(gap, mu):
        y0 = jnp.array([0, 0, R, v0, 0, 0, 0, 0, 0.0]).at[2].add(gap)
        model = ball(mu_static=0.1, mu_kinetic=mu)
        traj = sj.simulate(model, y0, 4.0, num_points=3, rtol=1e-12, atol=1e-12)
        return jnp.sum(traj.contact_events.t[:2])

    t1, t_star = np.sqrt(2 * h / G), K * v0 / ((1 + K) * mu_k * G)
    np.testing.assert_allclose(both_times(h, mu_k), t1 + t_star, rtol=1e-10)
    slopes = jax.grad(both_times, argnums=(0, 1))(h, mu_k)
    np.testing.assert_allclose(slopes, [1 / (G * t1), -t_star / mu_k], rtol=1e-8)
    step = 1e-5
    by_gap = (both_times(h + step, mu_k) - both_times(h - step, mu_k)) / (2 * step)
    by_mu = (both_times(h, mu_k + step) - both_times(h, mu_k - step)) / (2 * step)
    np.testing.assert_allclose([by_gap, by_mu], slopes, rtol=1e-6)


@large_program
def test_fit_recovers_mu_kinetic_from_a_billiard_balls_closed_form_path():
    """fit_trajectory through a slide and a grip: observations from the closed form (slide at
    -mu_k g until t* = k v0 / ((1 + k) mu_k g), then roll at v0 / (1 + k)), a guess 20% off."""
    v0, mu_k = 1.3, 0.3
    t_star = K * v0 / ((1 + K) * mu_k * G)
    t = np.linspace(0.1, 3.0, 30)
    sliding = v0 * t - mu_k * G * t**2 / 2
    rolled = v0 * t_star - mu_k * G * t_star**2 / 2 + v0 / (1 + K) * (t - t_star)
    observed = np.stack([np.where(t < t_star, sliding, rolled), np.zeros_like(t)], axis=1)
    guess = ball(mu_static=0.5, mu_kinetic=0.24)
    result = sj.fit.fit_trajectory(guess, jnp.array([0, 0, R, v0, 0, 0, 0, 0, 0.0]), t, observed,
                               params=("mu_kinetic",), fit_y0=False, progress=False,
                               rtol=1e-10, atol=1e-12)  # fmt: skip
    assert result.converged, result.message
    np.testing.assert_allclose(result.values["mu_kinetic"], mu_k, rtol=1e-7)


def test_a_batch_in_different_modes_gives_each_row_its_own_solve():
    model = ball(mu_static=0.5, restitution=0.5, landing_speed=0.05)
    rows = jnp.array([[0, 0, R + 0.3, 0.2, 0, 0, 0, 0, 0],  # flies, bounces
                      [0, 0, R, 1.0, 0, 0, 0, 0, 0],  # slides, grips
                      [0, 0, R, 0.5, 0, 0, 0, 5.0, 0]])  # rolls  # fmt: skip
    batch = run(model, rows, 2.0)
    for i, row in enumerate(rows):
        one = run(model, row, 2.0)
        np.testing.assert_array_equal(batch.ys[i], one.ys)
        np.testing.assert_array_equal(batch.contact_events.t[i], one.contact_events.t)
    assert set(np.asarray(batch.mode[:, 0])) == {sj.Mode.FLYING, sj.Mode.SLIDING, sj.Mode.ROLLING}


def test_bad_values_are_value_errors_naming_the_argument():
    start = jnp.array([0, 0, R, 1, 0, 0, 0, 0, 0])
    for options, match in (
        (dict(mu_static=-0.1), "mu_static"),
        (dict(mu_static=0.2, mu_kinetic=0.3), "mu_kinetic"),
        (dict(restitution=1.5), "restitution"),
        (dict(mu_kinetic=0.3), "mu_kinetic"),
        (dict(drag=sj.PowerSeriesDrag([-0.1])), "drag"),
        (dict(rolling_resistance=-0.1), "rolling_resistance"),
    ):
        with pytest.raises(ValueError, match=match):
            ball(**options)
    with pytest.raises(ValueError, match="radius"):
        sj.ContactBall(PLANE, radius=0.0)
    with pytest.raises(ValueError, match="not a valid initial state"):
        run(ball(), start.at[2].set(R / 2), 1.0)  # inside the surface
    with pytest.raises(ValueError, match="not a valid initial state"):
        run(ball(), start.at[5].set(-1.0), 1.0)  # touching and moving into it


def test_from_rolling_puts_the_centre_over_the_contact_with_the_rolling_spin():
    model = ball(surface(bowl=0.3))
    y = np.asarray(model.from_rolling(jnp.array([0.5, 0.2, 0.0, 0.1, 0.3])))
    p = np.array([0.5, 0.0, 0.15 * 0.25])
    n = np.array([-0.15, 0.0, 1.0]) / np.sqrt(1 + 0.15**2)
    np.testing.assert_allclose(y[:3], p + R * n, atol=1e-14)
    slip = y[3:6] - R * np.cross(y[6:9], n)
    np.testing.assert_allclose(slip, 0.0, atol=1e-14)
    np.testing.assert_allclose(R * y[6:9] @ n, 0.3, atol=1e-14)


def test_the_gap_has_the_sign_of_the_distance_minus_the_radius_and_is_it_to_first_order():
    """Against the distance minimised by scipy over the surface points within two radii of the
    point below (the only ones a ball can touch): centres just above and below the offset
    surface over the hill's steep flanks, and one high above the bowl."""
    model, f = ball(HILL_FIELD), HILLS[0]
    gap = jax.jit(jax.vmap(model.gap))
    rng = np.random.default_rng(3)
    contacts = rng.uniform(-2.5, 2.5, (40, 2))
    rolling = np.stack([contacts[:, 0], 0 * contacts[:, 0], contacts[:, 1], 0 * contacts[:, 0]], 1)
    on_offset = np.asarray(jax.vmap(model.from_rolling)(jnp.asarray(rolling)))[:, :3]
    heights = rng.uniform(-0.02, 0.02, 40) * R
    centres = on_offset + np.outer(heights, [0, 0, 1])
    centres = np.vstack([centres, [0.3, 0.2, 1e3]])

    def distance(c):
        starts = c[:2] + R * np.array([[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1]])
        runs = [minimize(lambda p: np.sum((c - [p[0], p[1], f(*p)]) ** 2), s, method="BFGS",
                         options={"gtol": 1e-14}) for s in starts]  # fmt: skip
        return np.sqrt(min(r.fun for r in runs)) - R

    ours = np.asarray(gap(jnp.asarray(np.hstack([centres, np.zeros((41, 6))]))))
    exact = np.array([distance(c) for c in centres])
    assert np.all(np.sign(ours) == np.sign(exact))
    assert np.all(np.abs(ours - exact)[:-1] <= 0.1 * exact[:-1] ** 2)  # measured: 0.02 d^2
    touching = np.asarray(gap(jnp.asarray(np.hstack([on_offset, np.zeros((40, 6))]))))
    np.testing.assert_allclose(touching, 0.0, atol=1e-14)


def test_a_ball_high_above_a_bowl_flies_a_parabola_in_a_few_steps():
    """Far above a bowl the surface point nearest the centre is on a far-off circle: the impact
    condition must not follow it (it once took thousands of steps for one second's flight)."""
    y0 = np.array([0.3, 0.2, 1e3, 0.5, 0.2, 5.0, 1.0, -2.0, 3.0])
    traj = run(ball(HILL_FIELD), y0, 1.0)
    assert int(traj.num_steps) <= 10
    assert events(traj) == [] and np.all(np.asarray(traj.mode) == sj.Mode.FLYING)
    t = np.asarray(traj.t)[:, None]
    parabola = y0[:3] + t * y0[3:6] - 0.5 * G * t**2 * np.array([0, 0, 1])
    np.testing.assert_allclose(np.asarray(traj.ys)[:, :3], parabola, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(traj.ys)[:, 6:], np.tile(y0[6:], (POINTS, 1)))


def dragged(field=PLANE, c1=0.0, c2=0.0, resistance=0.0, mu_static=0.5):
    """A ball with drag c1 |v| + c2 |v|^2 and rolling resistance: one program for every test."""
    return ball(field, drag=sj.PowerSeriesDrag([c1, c2]), rolling_resistance=resistance,
                mu_static=mu_static, mu_kinetic=0.3, restitution=0.5)  # fmt: skip


def test_a_flight_with_linear_drag_is_the_closed_form_and_the_energy_balances():
    """With drag c |v| (m = 1): v = v0 e^(-ct) - g (1 - e^(-ct)) / c along z; then bounces, each
    impact with its friction impulse on the spinning ball, with energy + energy_lost constant
    throughout (to 4e-10 at rtol 1e-12, 1e-8 at the default 1e-10: the integration's error)."""
    c, y0 = 0.2, np.array([0.0, 0.0, 2.0, 1.0, 0.5, 1.0, 3.0, -1.0, 2.0])
    traj = run(dragged(c1=c), y0, 6.0, rtol=1e-12, atol=1e-12)
    (t_land, kind, _), *rest = events(traj)
    assert kind == sj.ContactEvent.IMPACT and rest
    t = np.asarray(traj.t)[np.asarray(traj.t) < t_land][:, None]
    decay = (1 - np.exp(-c * t)) / c
    centre = y0[:3] + y0[3:6] * decay - G * np.array([0, 0, 1]) * (t - decay) / c
    np.testing.assert_allclose(np.asarray(traj.ys)[: len(t), :3], centre, atol=1e-10)
    total = np.asarray(traj.energy + traj.energy_lost)
    np.testing.assert_allclose(total, total[0], rtol=1e-9)


def test_a_billiard_ball_with_drag_grips_where_its_slip_vanishes():
    """Sliding with drag c |v|: v = (v0 + mu g / c) e^(-ct) - mu g / c and r w = mu g t / k, so
    the grip is at their crossing (brentq); then (1 + k) dv/dt = -c v."""
    c, v0, mu_k = 0.2, 1.3, 0.3
    traj = run(dragged(c1=c), [0, 0, R, v0, 0, 0, 0, 0, 0], 3.0)

    def sliding_speed(t):
        return (v0 + mu_k * G / c) * np.exp(-c * t) - mu_k * G / c

    t_star = brentq(lambda t: sliding_speed(t) - mu_k * G * t / K, 0.0, 3.0, xtol=1e-15)
    ((t, kind, after),) = events(traj)
    assert (kind, after) == (sj.ContactEvent.GRIP, sj.Mode.ROLLING)
    np.testing.assert_allclose(t, t_star, rtol=1e-9)
    times = np.asarray(traj.t)
    exact = np.where(times < t_star, sliding_speed(times),
                     sliding_speed(t_star) * np.exp(-c * (times - t_star) / (1 + K)))  # fmt: skip
    np.testing.assert_allclose(np.asarray(traj.ys)[:, 3], exact, atol=1e-9)


def test_a_rolling_ball_with_drag_and_resistance_is_rolling_balls_path():
    field = surface(bowl=0.3, hill=0.05, wx=2.0, wy=1.0)
    drag, resistance = sj.PowerSeriesDrag([0.05, 0.02]), 0.01
    state = jnp.array([0.8, 0.1, -0.3, 0.9, 0.07])
    rolling = sj.RollingBall(field, K, G, 1.0, drag, radius=R, rolling="marble",
                             rolling_resistance=resistance)  # fmt: skip
    roll = sj.simulate(rolling, state, 3.0, num_points=POINTS)
    contact = dragged(field, 0.05, 0.02, resistance, mu_static=5.0)
    traj = run(contact, contact.from_rolling(state), 3.0)
    assert roll.status == traj.status == sj.Status.SUCCESS and events(traj) == []
    np.testing.assert_allclose(traj.ys, contact.from_rolling(roll.ys), atol=1e-9)
    lost = np.asarray(roll.energy[0] - roll.energy)
    assert lost[-1] > 0.01 * abs(roll.energy[0])
    np.testing.assert_allclose(traj.energy_lost, lost, atol=1e-9)

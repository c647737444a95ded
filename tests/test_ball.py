"""RollingBall on any surface z = f(x, y), with a finite radius, against independent oracles."""

import warnings

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import sympy
from ball_reference import reference_ball
from hypothesis import given, settings
from hypothesis import strategies as st

import spherejax as sj
from spherejax._fit import orbit_fits

K, G = 0.4, 1.0


def landscape(x, y, exp=jnp.exp):
    """A non-axisymmetric landscape: a tilted, skewed bowl with a dimple."""
    return (
        0.3 * x**2 + 0.2 * y**2 + 0.1 * x * y + 0.05 * x**3
        - 0.2 * exp(-((x - 0.5) ** 2 + (y + 0.3) ** 2) / 0.5)
    )  # fmt: skip


LANDSCAPE = sj.HeightField(lambda x, y, p: p * landscape(x, y), 1.0)


def polar_to_ball(y0):
    rho, rhodot, phi, phidot = np.asarray(y0, dtype=float).T
    return np.stack(
        [
            rho * np.cos(phi),
            rhodot * np.cos(phi) - rho * phidot * np.sin(phi),
            rho * np.sin(phi),
            rhodot * np.sin(phi) + rho * phidot * np.cos(phi),
        ],
        axis=-1,
    )


def test_revolution_follows_the_polar_model():
    """Special cases 1 and 6 in both models, from three starts each, to 1e-8 of the scale."""
    for case in (1, 6):
        polar = sj.cases.special_case(case)
        model = polar.model
        ball = sj.RollingBall(sj.Revolution(model.surface), k=model.k, g=model.g, m=model.m)
        starts = np.array([[1, 1, 1, 1], [1.1, 1, 0.3, 0.9], [0.9, 0.1, 2, 1.05]])
        y0s = np.asarray(polar.y0) * starts
        ts = np.linspace(0.0, 10.0, 21)  # case 6 falls in at 13.5 s
        reference = sj.simulate(model, y0s, ts[-1], ts=ts, rtol=1e-12, atol=1e-14)
        traj = sj.simulate(ball, polar_to_ball(y0s), ts[-1], ts=ts, rtol=1e-12, atol=1e-14)
        assert np.all(np.asarray(traj.status) == np.asarray(reference.status))
        scale = np.max(np.asarray(y0s[:, 0]))
        np.testing.assert_allclose(traj.x, reference.x, atol=1e-8 * scale, rtol=0)
        np.testing.assert_allclose(traj.y, reference.y, atol=1e-8 * scale, rtol=0)
        np.testing.assert_allclose(traj.normal_force, reference.normal_force, rtol=1e-7, atol=1e-10)
        np.testing.assert_allclose(
            traj.angular_momentum, reference.angular_momentum, rtol=1e-8, atol=1e-12
        )
        # The polar view of a ball's samples (what fit_to_orbit compares) is the polar state.
        rho, rhodot, phi, phidot = orbit_fits._polar_samples(traj)
        np.testing.assert_allclose(rho, reference.rho, atol=1e-8 * scale)
        np.testing.assert_allclose(rhodot, reference.rhodot, atol=1e-7, rtol=1e-7)
        np.testing.assert_allclose(np.cos(phi), np.cos(reference.phi), atol=1e-7)
        np.testing.assert_allclose(phidot, reference.phidot, rtol=1e-7, atol=1e-9)


def test_a_landscape_agrees_with_a_newton_euler_reference():
    """scipy float64, from Newton–Euler with the contact forces (tests/ball_reference.py)."""
    ts = np.linspace(0.0, 10.0, 21)
    y0 = np.array([0.8, 0.0, 0.1, 0.5])
    for radius in (0.0, 0.1):
        expected = reference_ball(
            lambda x, y: landscape(x, y, exp=sympy.exp), y0, ts, radius=radius, k=K, g=G
        )
        model = sj.RollingBall(LANDSCAPE, k=K, g=G, radius=radius)
        traj = sj.simulate(model, y0, ts[-1], ts=ts, rtol=1e-12, atol=1e-14)
        assert traj.status == sj.Status.SUCCESS
        np.testing.assert_allclose(traj.ys, expected["states"], atol=1e-8, rtol=0)
        np.testing.assert_allclose(traj.position, expected["centre"], atol=1e-8, rtol=0)
        np.testing.assert_allclose(traj.normal_force, expected["normal_force"], atol=1e-8)
        np.testing.assert_allclose(traj.friction_force, expected["friction_force"], atol=1e-8)
        np.testing.assert_allclose(traj.energy, expected["energy"], atol=1e-9)


def _oscillation(model, y0s, periods, omegas):
    """Max |x(t) - A cos(omega t)| / A along each start's axis over `periods`."""
    t1 = periods * 2 * np.pi / np.min(omegas)
    ts = np.linspace(0.0, t1, 401)
    traj = sj.simulate(model, y0s, t1, ts=ts, rtol=1e-12, atol=1e-16)
    errors = []
    for i, omega in enumerate(omegas):
        axis = 0 if y0s[i, 0] != 0 else 2
        amplitude = y0s[i, axis]
        expected = amplitude * np.cos(omega * ts)
        errors.append(np.max(np.abs(np.asarray(traj.ys[i, :, axis]) - expected)) / amplitude)
    return np.array(errors)


def test_small_oscillations_on_an_elliptic_paraboloid():
    """omega^2 = g a / (1 + k) along x and g b / (1 + k) along y (docs/models.md)."""
    a, b, amplitude = 1.3, 0.45, 1e-4
    model = sj.RollingBall(sj.Paraboloid(a, b), k=K, g=G)
    y0s = np.array([[amplitude, 0.0, 0.0, 0.0], [0.0, 0.0, amplitude, 0.0]])
    omegas = np.sqrt(G * np.array([a, b]) / (1 + K))
    assert np.all(_oscillation(model, y0s, 3, omegas) < 1e-6)
    # The same solve with the frequencies swapped is far off: the test can fail.
    assert np.all(_oscillation(model, y0s, 3, omegas[::-1]) > 1e-1)


BOWL_RADIUS = 2.0
SPHERICAL_BOWL = sj.HeightField(
    lambda x, y, R: R - jnp.sqrt(R**2 - x**2 - y**2),
    BOWL_RADIUS,
    domain=lambda x, y, R: 0.9 * R**2 - x**2 - y**2,
)


def test_a_finite_ball_in_a_spherical_bowl_swings_with_R_minus_r():
    """omega^2 = g / ((1 + k) (R - r)): the centre moves on the sphere of radius R - r."""
    y0s = np.array([[1e-4, 0.0, 0.0, 0.0], [0.0, 0.0, 1e-4, 0.0]])
    for radius in (0.0, 0.5, 1.2):
        model = sj.RollingBall(SPHERICAL_BOWL, k=K, g=G, radius=radius)
        omega = np.sqrt(G / ((1 + K) * (BOWL_RADIUS - radius)))
        assert np.all(_oscillation(model, y0s, 2, [omega, omega]) < 1e-6), radius


def test_a_ball_that_no_longer_fits_stops_where_r_kappa_reaches_1():
    """On z = (3 x^2 + y^2) / 2 the curvature along x is 3 / (1 + 9 x^2)^(3/2); a ball of radius
    0.5 rolling down towards the floor stops where it reaches 2."""
    model = sj.RollingBall(sj.Paraboloid(3.0, 1.0), k=K, g=G, radius=0.5)
    traj = sj.simulate(model, jnp.array([1.0, 0.0, 0.0, 0.0]), 5.0)
    assert traj.status == sj.Status.BALL_DOES_NOT_FIT
    assert "two points" in traj.message and "curvature" in traj.message
    expected = np.sqrt((1.5 ** (2 / 3) - 1) / 9)
    # The contact point's speed diverges there: it is located to FIT_TOLERANCE.
    np.testing.assert_allclose(traj.y_end[0], expected, rtol=1e-4)
    # From the floor itself it cannot start.
    start = sj.simulate(model, jnp.array([0.0, 0.1, 0.0, 0.0]), 5.0)
    assert start.status == sj.Status.BALL_DOES_NOT_FIT and start.t_end == 0.0


def _grid(n, pad=1.2):
    x, y = np.linspace(-pad, pad, n), np.linspace(-pad * 0.9, pad * 0.9, n + 3)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    return sj.GridSurface(x, y, np.asarray(landscape(xx, yy)))


def test_a_grid_converges_to_its_height_field_at_the_splines_order():
    """A spline of degree 7: heights at the eighth power of the spacing or faster, curvature at
    the sixth (interior points; from 21 to 41 points the orders are 10.1 and 8.5)."""
    points = jnp.asarray(np.random.default_rng(0).uniform(-0.8, 0.8, (40, 2)))

    @jax.jit
    def errors(grid):
        grid = grid.prepared()
        value = jax.vmap(lambda p: grid.height(*p) - LANDSCAPE.height(*p))(points)
        hessian = jax.vmap(lambda p: grid.hessian(*p) - LANDSCAPE.hessian(*p))(points)
        return jnp.max(jnp.abs(value)), jnp.max(jnp.abs(hessian))

    coarse, fine = errors(_grid(21)), errors(_grid(41))
    orders = np.log2(np.array(coarse) / np.array(fine))
    assert orders[0] > 7.5 and orders[1] > 5.5, orders
    assert fine[0] < 1e-10


def test_a_grid_solve_follows_the_height_field_and_stops_at_the_grid_edge():
    grid = sj.RollingBall(_grid(161), k=K, g=G)
    exact = sj.RollingBall(LANDSCAPE, k=K, g=G)
    y0s = np.array([[0.8, 0.0, 0.1, 0.5], [0.3, 2.0, 0.0, 0.0]])  # the second runs off the grid
    ts = np.linspace(0.0, 4.0, 9)
    on_grid = sj.simulate(grid, y0s, ts[-1], ts=ts)
    analytic = sj.simulate(exact, y0s[:1], ts[-1], ts=ts)
    assert on_grid.status[0] == sj.Status.SUCCESS
    np.testing.assert_allclose(on_grid.ys[0], analytic.ys[0], atol=1e-5)
    assert on_grid.status[1] == sj.Status.SINGULAR
    assert "edge" in on_grid.stop_reasons[int(on_grid.stop_index[1])]
    np.testing.assert_allclose(on_grid.y_end[1, 0], 1.2, atol=1e-9)
    assert np.all(np.isfinite(on_grid.y_end))


def test_the_final_state_is_differentiable_in_the_grid_heights():
    """The derivative of the final state along a random direction of all the heights (forward
    mode) against central differences of controlled solves.

    The grid's 7 x 6 points give a spline of degree 5 on both axes. They agree to 7e-6, which is
    the central difference's own error (it falls as the step squared: 7e-4 at a step of 1e-4);
    with the C2 cubic spline before, whose third derivatives jump at its knots, the derivative
    itself was off by 2e-4 at this rtol.
    """
    x, y = np.linspace(-1.5, 1.5, 7), np.linspace(-1.4, 1.4, 6)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    heights = jnp.asarray(0.3 * xx**2 + 0.2 * yy**2)
    y0 = jnp.array([0.5, 0.0, 0.2, 0.3])
    options = dict(num_points=2, rtol=1e-12, atol=1e-14, adjoint=diffrax.ForwardMode())

    def final(z):
        model = sj.RollingBall(sj.GridSurface(x, y, z), k=K, g=G)
        return sj.simulate(model, y0, 2.0, **options).y_end

    direction = jnp.asarray(np.random.default_rng(1).normal(size=heights.shape))
    _, derivative = jax.jvp(final, (heights,), (direction,))
    step = 1e-5
    fd = (final(heights + step * direction) - final(heights - step * direction)) / (2 * step)
    np.testing.assert_allclose(derivative, fd, rtol=1e-4, atol=1e-8)
    assert np.min(np.abs(np.asarray(derivative))) > 1e-4


def test_energy_is_conserved_and_batches_are_isolated():
    """Energy to 1e-9 over 300 s; a row's result is the same whatever its neighbours are (a NaN
    start, or another trajectory)."""
    model = sj.RollingBall(LANDSCAPE, k=K, g=G, radius=0.1)
    good = np.array([0.8, 0.0, 0.1, 0.5])
    options = dict(num_points=301, rtol=1e-11, atol=1e-13)
    neighbours = ([np.nan, 0, 0, 0], [0.0, 3.0, 0.0, 0.0])
    batches = [
        sj.simulate(model, np.stack([good, other, good * [1.1, 1, 1, 1]]), 300.0, **options)
        for other in neighbours
    ]
    assert list(np.asarray(batches[0].status)) == [0, sj.Status.INVALID_INPUT, 0]
    energy = np.asarray(batches[0].energy)
    for row in (0, 2):
        drift = np.max(np.abs(energy[row] - energy[row, 0])) / abs(energy[row, 0])
        assert drift < 1e-9, drift
        np.testing.assert_array_equal(batches[0].ys[row], batches[1].ys[row])
        assert batches[0].num_steps[row] == batches[1].num_steps[row]


def test_lift_off_drag_resistance_and_events_act_on_a_ball():
    """Released at the top of a dome of radius R, a ball leaves it where cos(theta) =
    2 / (3 + k) (energy (1 + k) v^2 / 2 = g R (1 - cos theta), and N = 0 at v^2 = g R cos theta);
    with drag and rolling resistance its energy only falls; a user event stops it at x = 0.5."""
    dome = sj.HeightField(
        lambda x, y, R: jnp.sqrt(R**2 - x**2 - y**2) - R,
        1.0,
        domain=lambda x, y, R: 0.99 * R**2 - x**2 - y**2,
    )
    start = jnp.array([1e-4, 0.0, 0.0, 0.0])
    free = sj.simulate(sj.RollingBall(dome, k=K, g=G), start, 20.0, num_points=201)
    assert free.status == sj.Status.LIFTOFF
    cos_theta = float(free.model.position(free.y_end)[2]) + 1.0  # (z + R) / R with R = 1
    np.testing.assert_allclose(cos_theta, 2 / (3 + K), rtol=1e-6)
    model = sj.RollingBall(
        dome, k=K, g=G, drag=sj.PowerSeriesDrag((0.02, 0.01)), rolling_resistance=0.01
    )
    nudged = jnp.array([0.05, 0.0, 0.0, 0.0])
    traj = sj.simulate(model, nudged, 30.0, num_points=201)
    assert traj.status == sj.Status.LIFTOFF
    assert abs(float(model.normal_force(traj.y_end))) < 1e-8
    energy = np.asarray(traj.energy)
    energy = energy[np.isfinite(energy)]
    assert np.all(np.diff(energy) <= 1e-12) and energy[-1] < energy[0]
    stopped = sj.simulate(model, nudged, 30.0, events=[lambda t, y, m: y[0] - 0.5])
    assert stopped.status == sj.Status.EVENT
    np.testing.assert_allclose(stopped.y_end[0], 0.5, atol=1e-10)


def test_a_nan_height_is_a_status_never_a_nan_state():
    surface = sj.HeightField(lambda x, y, p: jnp.where(x < 0.5, 0.2 * x**2, jnp.nan) + y**2)
    traj = sj.simulate(sj.RollingBall(surface), jnp.array([0.0, 1.0, 0.0, 0.0]), 5.0)
    assert traj.status in (sj.Status.NONFINITE, sj.Status.SINGULAR)
    assert np.all(np.isfinite(traj.y_end)) and float(traj.y_end[0]) < 0.5


def test_sweeps_and_fits_take_surface_paths():
    model = sj.RollingBall(sj.Paraboloid(1.0, 0.5), k=K, g=G)
    y0s, params = sj.sweep_grid([0.5, 0.0, 0.0, 0.0], {"surface.a": [0.5, 1.0, 2.0]}, model=model)
    result = sj.sweep(model, y0s, 5.0, params=params, progress=False)
    assert list(result.status) == [0, 0, 0]
    np.testing.assert_allclose(result.rho_max, 0.5, rtol=1e-6)  # released at rest at x = 0.5
    assert np.all(result.energy_drift < 1e-8)  # sweep's default rtol 1e-10
    t_obs = np.linspace(0.0, 3.0, 31)
    truth = sj.simulate(model, y0s[0], t_obs[-1], ts=t_obs)
    observed = np.stack([truth.x, truth.y], axis=-1)
    guess = sj.RollingBall(sj.Paraboloid(1.3, 0.5), k=K, g=G)
    fit = sj.fit.fit_trajectory(
        guess, y0s[0], t_obs, observed, params=("surface.a",), fit_y0=False, progress=False
    )
    np.testing.assert_allclose(fit.values["surface.a"], 1.0, rtol=1e-6)


def test_bad_values_are_refused_with_a_message():
    with pytest.raises(ValueError, match="radius=-0.1 is not allowed"):
        sj.RollingBall(sj.Paraboloid(), radius=-0.1)
    for model in (sj.RollingBall, sj.RollingSphere):
        surface = sj.Paraboloid() if model is sj.RollingBall else sj.PowerSurface()
        with pytest.raises(ValueError, match="rolling must be 'rubber' or 'marble', got 'glass'"):
            model(surface, rolling="glass")
    with pytest.raises(ValueError, match="surface z = f"):
        sj.RollingBall(sj.PowerSurface())
    x = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="strictly increasing"):
        sj.GridSurface(x[::-1], x, np.zeros((5, 5)))
    with pytest.raises(ValueError, match="NaN"):
        sj.GridSurface(x, x, np.full((5, 5), np.nan))
    with pytest.raises(ValueError, match=r"shape \(len\(x\), len\(y\)\) = \(5, 5\)"):
        sj.GridSurface(x, x, np.zeros((5, 4)))
    with pytest.raises(ValueError, match="must take \\(x, y, params\\)"):
        sj.HeightField(lambda x, y: x)
    with pytest.raises(ValueError, match="y0 must have shape \\(4,\\)"):
        sj.simulate(sj.RollingBall(sj.Paraboloid()), jnp.zeros(3), 1.0)


finite_or_not = st.one_of(st.floats(-3, 3), st.just(np.nan), st.just(np.inf))


@settings(max_examples=25, deadline=None)
@given(
    a=finite_or_not,
    b=st.floats(-2, 3),
    radius=st.one_of(st.floats(-0.2, 1.5), st.just(np.nan)),
    k=st.floats(-1.2, 0.9),
    y0=st.lists(finite_or_not, min_size=4, max_size=4),
    batched=st.booleans(),
)
def test_fuzz_a_ball_ends_in_a_value_error_or_a_status(a, b, radius, k, y0, batched):
    """Any parameters and start: a ValueError at construction or call, or a status whose
    reached samples are finite and whose later samples are NaN."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # k outside [0, 2/3]
            model = sj.RollingBall(sj.Paraboloid(a, b), k=k, radius=radius)
    except ValueError:
        return
    y = np.stack([y0, [0.5, 0.0, 0.1, 0.2]]) if batched else np.asarray(y0)
    try:
        traj = sj.simulate(model, y, 3.0, num_points=7, max_steps=5_000)
    except ValueError:
        return
    statuses = np.atleast_1d(np.asarray(traj.status))
    ys = np.asarray(traj.ys).reshape(len(statuses), 7, 4)
    for status, samples, end in zip(statuses, ys, np.atleast_1d(traj.t_end), strict=True):
        assert np.isfinite(end)
        reached = np.asarray(traj.t) <= end
        if status == sj.Status.SUCCESS:
            assert np.all(np.isfinite(samples))
        elif status != sj.Status.INVALID_INPUT:
            assert np.all(np.isfinite(samples[reached])) and np.all(np.isnan(samples[~reached]))


@settings(max_examples=40, deadline=None)
@given(
    nx=st.integers(2, 6),
    ny=st.integers(2, 6),
    shape=st.tuples(st.integers(1, 7), st.integers(1, 7)),
    spoil=st.sampled_from(["none", "nan", "reverse", "repeat"]),
)
def test_fuzz_a_grid_is_built_or_refused_with_a_value_error(nx, ny, shape, spoil):
    x, y = np.arange(float(nx)), np.arange(float(ny)) * 0.5
    z = np.ones(shape)
    if spoil == "nan":
        z[0, 0] = np.nan
    elif spoil == "reverse":
        x = x[::-1]
    elif spoil == "repeat" and nx > 1:
        x[1] = x[0]
    try:
        grid = sj.GridSurface(x, y, z)
    except ValueError as error:
        assert "GridSurface" in str(error)
        return
    assert spoil == "none" and shape == (nx, ny) and min(nx, ny) >= 4
    assert np.isfinite(float(grid.prepared().height(x[1], y[1])))

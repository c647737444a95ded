"""Moving surfaces against independent oracles: the flat turntable's circle (Weltner), a
Newton–Euler rigid-body reference with the moving constraint (scipy), the fixed surface as the
limit, Brouwer's window for a point mass, the co-rotating linearisation against Floquet
multipliers and long integrations, the spinning bowl's two modes, and the derivatives of the
window edge."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
import sympy
from rotating_reference import rotating_reference

import spherejax as sj
from spherejax import analysis

TIGHT = dict(rtol=1e-12, atol=1e-13)
X, Y = sympy.symbols("x y")
LANDSCAPE = 0.3 * X**2 - 0.2 * Y**2 + 0.1 * X * Y**2  # no symmetry at all
FIELD = sj.HeightField(lambda x, y, p: 0.3 * x**2 - 0.2 * y**2 + 0.1 * x * y**2)


def saddle(k, b, omega, rolling="rubber"):
    """A point ball on z = (x^2 + b y^2) / 2 turning at omega (a saddle for b < 0)."""
    return sj.RollingBall(sj.Rotating(sj.Paraboloid(1.0, b), omega), k=k, rolling=rolling)


def with_spin(rolling, state, spin=0.2):
    """(x, xdot, y, ydot) with the marble's spin, and the surface's angle 0."""
    return np.array(list(state) + ([spin] if rolling == "marble" else []) + [0.0])


@pytest.mark.parametrize("rolling", ["rubber", "marble"])
def test_a_surface_turning_at_zero_rate_is_the_fixed_surface(rolling):
    for radius in (0.0, 0.05):
        fixed = sj.RollingBall(FIELD, k=0.4, radius=radius, rolling=rolling)
        still = sj.RollingBall(sj.Rotating(FIELD, 0.0), k=0.4, radius=radius, rolling=rolling)
        for state in ([0.4, 0.1, -0.3, 0.5], [-0.7, -0.2, 0.6, 0.3]):
            y, y_still = with_spin(rolling, state)[:-1], with_spin(rolling, state)
            field = still.vector_field(0.0, y_still)
            np.testing.assert_allclose(field[:-1], fixed.vector_field(0.0, y), rtol=1e-13)
            assert field[-1] == 0.0
            for name in ("energy", "normal_force", "friction_force", "angular_momentum"):
                expected = getattr(fixed, name)(y)
                np.testing.assert_allclose(getattr(still, name)(y_still), expected, rtol=1e-13)
            np.testing.assert_allclose(still.jacobi_integral(y_still), fixed.energy(y), rtol=1e-13)


@pytest.mark.parametrize("rolling", ["rubber", "marble"])
def test_a_ball_on_a_turntable_circles_at_k_over_1_plus_k_of_its_rate(rolling):
    """Weltner (1979): (1 + k) a = k omega e_z x v, a circle at k omega / (1 + k) of radius
    |v0| (1 + k) / (k omega), wherever the ball starts and whatever its spin."""
    k, omega, t1 = 0.4, 1.3, 10.0
    model = sj.RollingBall(sj.Rotating(sj.Paraboloid(0.0, 0.0), omega), k=k, rolling=rolling)
    y0 = with_spin(rolling, [1.0, 0.3, -0.5, 0.5])
    ts = np.linspace(0.0, t1, 101)
    traj = sj.simulate(model, y0, t1, ts=ts, **TIGHT)
    assert traj.status == sj.Status.SUCCESS
    rate = k * omega / (1 + k)
    velocity = np.array([0.3, 0.5])
    centre = np.array([1.0, -0.5]) + np.array([-velocity[1], velocity[0]]) / rate
    offset = np.stack([traj.x - centre[0], traj.y - centre[1]], -1)
    radius = np.linalg.norm(velocity) * (1 + k) / (k * omega)
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), radius, atol=1e-9 * radius)
    angle = np.unwrap(np.arctan2(offset[:, 1], offset[:, 0]))
    np.testing.assert_allclose(angle - angle[0], rate * ts, atol=1e-9)
    # The table does work on the ball (its energy changes); the co-rotating integral is kept.
    jacobi = np.asarray(traj.jacobi_integral)
    assert np.ptp(jacobi) < 1e-9 * np.abs(jacobi[0])
    assert np.ptp(np.asarray(traj.energy)) > 0.1


@pytest.mark.parametrize("rolling", ["rubber", "marble"])
def test_a_turning_landscape_agrees_with_a_newton_euler_reference(rolling):
    omega, ts = 0.7, np.linspace(0.0, 4.0, 21)
    for radius in (0.0, 0.05):
        model = sj.RollingBall(sj.Rotating(FIELD, omega), k=0.4, radius=radius, rolling=rolling)
        y0 = with_spin(rolling, [0.4, 0.1, -0.1, 0.3])
        traj = sj.simulate(model, y0, 4.0, ts=ts, **TIGHT)
        reference = rotating_reference(
            LANDSCAPE, radius, 0.4, 1.0, omega, [0.4, 0.1, -0.1, 0.3, 0.2], ts, rolling=rolling
        )
        assert traj.status == sj.Status.SUCCESS and reference["status"] == 0
        states = reference["states"] if rolling == "marble" else reference["states"][:, :4]
        np.testing.assert_allclose(np.asarray(traj.ys)[:, :-1], states, atol=1e-8)
        np.testing.assert_allclose(traj.surface_angle, omega * ts, rtol=1e-13)
        centre = np.stack([traj.x, traj.y, traj.z], -1)
        np.testing.assert_allclose(centre, reference["centre"], atol=1e-8)
        np.testing.assert_allclose(traj.normal_force, reference["normal_force"], atol=1e-8)
        friction = np.linalg.norm(reference["friction"], axis=1)
        np.testing.assert_allclose(traj.friction_force, friction, atol=1e-8)
        np.testing.assert_allclose(traj.energy, reference["energy"], atol=1e-8)
        np.testing.assert_allclose(traj.jacobi_integral, reference["jacobi"], atol=1e-8)
        assert np.ptp(np.asarray(traj.jacobi_integral)) < 1e-9
        assert np.ptp(np.asarray(traj.energy)) > 1e-2


def brouwer_window(a, b):
    """Brouwer (1918) for a point mass on the saddle (a x^2 - b y^2) / 2 turning at omega, with
    b > a > 0 (g = 1): trapped iff a < omega^2 < (a + b)^2 / (8 (b - a))."""
    return np.sqrt(a), (a + b) / np.sqrt(8 * (b - a))


def test_the_point_mass_limit_is_brouwers_window(host_callbacks):
    """Also: the edges' root finds hold no host callback, so they are compiled once for all
    processes, and a bracket without an edge gives NaN."""
    for ratio in (1.5, 2.0):
        model = saddle(0.0, -ratio, 1.0)
        lower, upper = brouwer_window(1.0, ratio)
        np.testing.assert_allclose(analysis.trap_windows(model), [[lower, upper]], rtol=1e-12)
        # Root finding on the Floquet margin finds both edges without the closed form.
        low_edge = analysis.trap_edge(model, 0.9 * lower, 0.5 * (lower + upper))
        high_edge = analysis.trap_edge(model, 0.5 * (lower + upper), 1.1 * upper)
        assert abs(low_edge - lower) < 1e-6 and abs(high_edge - upper) < 1e-6
    # A bracket inside the window holds no edge: NaN, not an error.
    assert np.isnan(analysis.trap_edge(model, 1.01 * lower, 0.99 * upper))
    assert host_callbacks == []


def lab_multipliers(model, spin=0.0):
    """The lab frame's Floquet multipliers over pi / omega from the co-rotating exponents: the
    frame has turned by pi, which is -1 on the plane."""
    omega = float(model.surface.omega)
    return -np.exp(np.asarray(analysis.corotating_exponents(model, spin)) * np.pi / omega)


def assert_same_set(found, expected, tolerance):
    """Every expected value has a found value within tolerance, one to one."""
    found = list(np.asarray(found))
    for value in expected:
        distances = np.abs(np.asarray(found) - value)
        assert distances.min() < tolerance, (value, found)
        found.pop(int(np.argmin(distances)))


def test_floquet_multipliers_match_the_corotating_linearisation():
    # The rubber ball inside the first window, between windows, and inside the second.
    for omega in (1.05, 2.0, 4.5):
        model = saddle(0.4, -2.0, omega)
        floquet = analysis.floquet_multipliers(model, np.zeros(5), np.pi / omega)
        assert floquet.status == sj.Status.SUCCESS
        assert floquet.names == ("x", "xdot", "y", "ydot")
        assert_same_set(floquet.multipliers, lab_multipliers(model), 1e-8)
        stable = np.all(np.abs(lab_multipliers(model)) < 1 + 1e-9)
        assert stable == (omega != 2.0)
        assert (float(analysis.trap_margin(model, omega)) > 0) == stable
    # A traced period that is not positive is INVALID_INPUT (a concrete one raises ValueError).
    invalid = jax.jit(lambda t: analysis.floquet_multipliers(model, np.zeros(5), t))(-1.0)
    assert invalid.status == sj.Status.INVALID_INPUT and np.all(np.isnan(invalid.monodromy))
    # The marble with spin: its spin shifts the exponents (k s terms), and the spin's own
    # multiplier is 1.
    spin, omega = 0.3, 1.05
    marble = saddle(0.4, -2.0, omega, rolling="marble")
    y0 = np.array([0.0, 0.0, 0.0, 0.0, spin, 0.0])
    floquet = analysis.floquet_multipliers(marble, y0, np.pi / omega)
    assert floquet.status == sj.Status.SUCCESS
    assert_same_set(floquet.multipliers, [*lab_multipliers(marble, spin), 1.0], 1e-8)
    shifted = lab_multipliers(marble, spin) - lab_multipliers(marble, 0.0)
    assert np.max(np.abs(np.sort_complex(shifted))) > 1e-3


@pytest.mark.parametrize("k", [0.4, 2 / 3])
def test_rolling_windows_agree_with_floquet_on_both_sides_of_every_edge(k):
    model = saddle(k, -2.0, 1.0)
    windows = analysis.trap_windows(model)
    assert windows.shape == (2, 2) and np.isinf(windows[-1, 1])  # a second window, unbounded
    for lower, upper in windows:
        assert float(analysis.trap_margin(model, lower * 1.01)) > 0
        assert float(analysis.trap_margin(model, lower * 0.99)) < 0
        if np.isfinite(upper):
            assert float(analysis.trap_margin(model, upper * 0.99)) > 0
            assert float(analysis.trap_margin(model, upper * 1.01)) < 0


def test_rolling_windows_agree_with_long_integrations():
    """A ball displaced by 1e-3 from the centre stays within 2e-2 for 60 s (10 to 40 turns) 2%
    inside every edge of the k = 2/5 windows, and leaves 2% outside: a sweep over the rate, each
    row stopped by an event where it leaves."""
    model = saddle(0.4, -2.0, 1.0)
    windows = analysis.trap_windows(model)
    edges = windows.ravel()[np.isfinite(windows.ravel())]
    rates = np.concatenate([edges * 0.98, edges * 1.02])

    def leaves(t, y, model):
        return 2e-2 - jnp.hypot(y[0], y[2])

    y0s, params = sj.sweep_grid([1e-3, 0.0, 1e-3, 0.0, 0.0], {"surface.omega": rates}, model=model)
    result = sj.sweep(
        model, y0s, 60.0, params=params, events=(leaves,), chunk_size=len(rates), progress=False
    )
    inside = [any(lower < rate < upper for lower, upper in windows) for rate in rates]
    assert sum(inside) == 3
    expected = np.where(inside, sj.Status.SUCCESS, sj.Status.EVENT)
    np.testing.assert_array_equal(result.status, expected)
    margins = [float(analysis.trap_margin(model, rate)) for rate in rates]
    np.testing.assert_array_equal(np.greater(margins, 0), inside)


def test_floquet_decides_circular_orbits_on_a_funnel():
    """A circular orbit of period T = 2 pi / phidot: its radial pair of multipliers is
    exp(+-i 4 pi^2 / (apsidal angle)) where 3 + rho f''/f' > 0, and exp(+-sigma T),
    sigma = phidot sqrt(-(3 + rho f''/f') / (1 + f'^2)), where it is negative (small
    oscillations about the circle, docs/orbit-analysis.md); the other two are 1 (the orbit's
    phase and its angular momentum), a Jordan block, so that they are found only to the square
    root of the integration's error."""
    for a, n in ((1.0, 0.5), (-1.0, -3.0)):
        model = sj.RollingSphere(sj.PowerSurface(a, 0.0, n), k=0.4)
        phidot = float(analysis.circular_phidot(model, 1.0))
        floquet = analysis.floquet_multipliers(model, [1.0, 0.0, 0.0, phidot], 2 * np.pi / phidot)
        slope, shape = a * n, 3 + (n - 1)
        if analysis.circular_orbit_stable(model, 1.0):
            phase = 4 * np.pi**2 / float(analysis.small_oscillation_apsidal_angle(model, 1.0))
            pair = np.exp(1j * phase * np.array([1, -1]))
        else:
            sigma = phidot * np.sqrt(-shape / (1 + slope**2))
            pair = np.exp(sigma * 2 * np.pi / phidot * np.array([1, -1]))
        unit, radial = split_unit_pair(floquet.multipliers)
        assert_same_set(radial, pair, 1e-8)
        assert np.max(np.abs(unit - 1)) < 1e-4
    # A spinning funnel: the circle at rate w of a point ball needs (1 + k) w^2 - k omega w =
    # g f'/rho (step 4 of docs/models.md along the meridian); it stays a circle, and its
    # multipliers decide its stability.
    k, omega = 0.4, 0.7
    funnel = sj.RollingBall(sj.Rotating(sj.PowerSurface(1.0, 0.0, 0.5), omega), k=k)
    rate = max(np.roots([1 + k, -k * omega, -0.5]))
    y0 = [1.0, 0.0, 0.0, rate, 0.0]
    traj = sj.simulate(funnel, y0, 2 * np.pi / rate, **TIGHT)
    np.testing.assert_allclose(np.hypot(traj.x, traj.y), 1.0, atol=1e-9)
    floquet = analysis.floquet_multipliers(funnel, y0, 2 * np.pi / rate)
    unit, radial = split_unit_pair(floquet.multipliers)
    assert floquet.status == sj.Status.SUCCESS and np.max(np.abs(unit - 1)) < 1e-4
    np.testing.assert_allclose(np.abs(radial), 1.0, atol=1e-8)  # on the unit circle: stable
    assert np.min(np.abs(radial - 1)) > 1e-2


def split_unit_pair(multipliers):
    """The two multipliers nearest 1 and the other two."""
    multipliers = np.asarray(multipliers)
    order = np.argsort(np.abs(multipliers - 1))
    return multipliers[order[:2]], multipliers[order[2:]]


def test_what_a_turning_surface_refuses():
    with pytest.raises(ValueError, match="rolling_resistance on a Rotating surface"):
        sj.RollingBall(sj.Rotating(FIELD, 1.0), rolling_resistance=0.01)
    with pytest.raises(ValueError, match="Rotating needs a surface"):
        sj.Rotating("flat", 1.0)
    with pytest.raises(ValueError, match="omega=nan"):
        sj.Rotating(FIELD, np.nan)
    with pytest.raises(ValueError, match="point contact"):
        analysis.trap_windows(
            sj.RollingBall(sj.Rotating(sj.Paraboloid(1.0, -2.0), 1.0), radius=0.1)
        )
    with pytest.raises(ValueError, match="turning paraboloid"):
        analysis.trap_windows(sj.RollingBall(sj.Rotating(FIELD, 1.0)))
    with pytest.raises(ValueError, match="y0 must have shape"):
        analysis.floquet_multipliers(saddle(0.4, -2.0, 1.0), np.zeros(4), 1.0)


def test_a_config_file_turns_the_surface(tmp_path):
    from spherejax._command import config as _config

    path = tmp_path / "trap.toml"
    path.write_text(
        '[surface]\nkind = "paraboloid"\na = 1.0\nb = -2.0\nomega = 1.04\n'
        "[sphere]\nk = 0.4\n[initial]\nx = 0.01\nsurface_angle = 0.5\n"
    )
    model, y0 = _config.model_and_state(_config.load(path))
    assert isinstance(model.surface, sj.Rotating) and float(model.surface.omega) == 1.04
    assert model.state_names[-1] == "surface_angle" and y0 == [0.01, 0.0, 0.0, 0.0, 0.5]


def test_a_spinning_bowl_oscillates_in_its_two_circular_modes():
    """On z = a rho^2 / 2 turning at omega, x + i y = A e^(i nu+ t) + B e^(i nu- t) with
    (1 + k) nu^2 - k omega nu - g a = 0 (docs/models.md); in the turning frame the exponents
    are i (nu - omega)."""
    k, a, omega = 0.4, 1.0, 0.8
    model = saddle(k, a, omega)
    nu = np.roots([1 + k, -k * omega, -a])
    amplitude, t1 = 1e-4, 30.0
    ts = np.linspace(0.0, t1, 301)
    traj = sj.simulate(model, [amplitude, 0.0, 0.0, 0.7 * amplitude, 0.0], t1, ts=ts, **TIGHT)
    zeta = np.asarray(traj.x + 1j * traj.y)
    basis = np.exp(1j * np.outer(ts, nu))
    coefficients = np.linalg.lstsq(basis, zeta, rcond=None)[0]
    assert np.max(np.abs(basis @ coefficients - zeta)) < 1e-6 * amplitude
    wrong = np.exp(1j * np.outer(ts, nu * (1 + 1e-4)))
    misfit = wrong @ np.linalg.lstsq(wrong, zeta, rcond=None)[0] - zeta
    assert np.max(np.abs(misfit)) > 1e-4 * amplitude
    exponents = np.asarray(analysis.corotating_exponents(model))
    assert_same_set(exponents.imag, [*(nu - omega), *(omega - nu)], 1e-12)


def test_the_window_edge_and_the_most_robust_rate_are_differentiable(host_callbacks):
    """Against the closed form's slope and scipy; the derivative holds no host callback, so it is
    compiled once for all processes."""

    def edge(b):
        return analysis.trap_edge(saddle(0.4, b, 1.0), 1.02, 1.3)

    def closed_form(b):
        return analysis.trap_windows(saddle(0.4, b, 1.0))[0, 1]

    value, slope = jax.jvp(edge, (jnp.asarray(-2.0),), (jnp.asarray(1.0),))
    step = 1e-5
    finite_difference = (closed_form(-2.0 + step) - closed_form(-2.0 - step)) / (2 * step)
    assert abs(value - closed_form(-2.0)) < 1e-9
    assert abs(slope - finite_difference) < 1e-6 * abs(finite_difference)
    assert host_callbacks == []
    # The most robust rate maximises the margins' geometric mean: against scipy's bounded
    # search on the same mean from the closed-form exponents.
    model = saddle(0.4, -2.0, 1.0)
    lower, upper = analysis.trap_windows(model)[0]
    rate, robustness = analysis.most_robust_rate(model, lower, upper)
    best = scipy.optimize.minimize_scalar(
        lambda w: -closed_form_robustness(saddle(0.4, -2.0, w)),
        bounds=(lower, upper),
        method="bounded",
        options=dict(xatol=1e-9),
    )
    assert abs(rate - best.x) < 1e-6 and abs(robustness + best.fun) < 1e-9


def closed_form_robustness(model):
    """The geometric mean of the stability margins from the multipliers of the closed form."""
    rho = lab_multipliers(model)
    trace = np.sum(rho).real
    second = np.sum([rho[i] * rho[j] for i in range(4) for j in range(i + 1, 4)]).real
    margins = np.array([2 - 2 * trace + second, 2 + 2 * trace + second, trace**2 - 4 * second + 8])
    return float(np.exp(np.mean(np.log(margins / 16))))

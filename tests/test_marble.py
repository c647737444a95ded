"""The marble (classical rolling, free spin about the normal) against independent oracles: a
Newton–Euler rigid-body reference in scipy, Routh's linear integrals, energy, exact identities,
the polar form against the Cartesian one, the reduction's quadratures against integration, and
a model comparison that picks the model that generated the data."""

import jax.numpy as jnp
import numpy as np
import pytest
import sympy
from marble_reference import marble_reference

import spherejax as sj
from spherejax import analysis, fit

TIGHT = dict(rtol=1e-12, atol=1e-13)
X, Y = sympy.symbols("x y")
LANDSCAPE = 0.3 * X**2 - 0.2 * Y**2 + 0.1 * X * Y**2  # no symmetry at all
SADDLE_LANDSCAPE = sj.HeightField(lambda x, y, p: 0.3 * x**2 - 0.2 * y**2 + 0.1 * x * y**2)


@pytest.mark.parametrize("radius", [0.0, 0.05])
def test_marble_matches_a_newton_euler_rigid_body_reference(radius):
    model = sj.RollingBall(SADDLE_LANDSCAPE, k=0.4, g=1.0, radius=radius, rolling="marble")
    y0 = np.array([0.4, 0.1, -0.3, 0.5, 0.2])
    ts = np.linspace(0.0, 5.0, 26)
    traj = sj.simulate(model, y0, 5.0, ts=ts, **TIGHT)
    reference = marble_reference(LANDSCAPE, radius, 0.4, 1.0, y0, ts)
    assert traj.status == sj.Status.SUCCESS and reference["status"] == 0
    np.testing.assert_allclose(traj.ys, reference["states"], atol=1e-8)
    np.testing.assert_allclose(traj.spin, reference["states"][:, 4], atol=1e-8)
    np.testing.assert_allclose(
        np.stack([traj.x, traj.y, traj.z], -1), reference["centre"], atol=1e-8
    )
    # Contact forces against Newton in space: N = R.n, |f| = |R_t| (per unit mass, m = 1).
    np.testing.assert_allclose(traj.normal_force, reference["normal_force"], atol=1e-8)
    friction = np.linalg.norm(reference["friction"], axis=1)
    np.testing.assert_allclose(traj.friction_force, friction, atol=1e-8)
    # The spin is not a small correction: the rubber ball's path is far from the marble's.
    rubber = sj.simulate(
        sj.RollingBall(SADDLE_LANDSCAPE, k=0.4, radius=radius), y0[:4], 5.0, ts=ts, **TIGHT
    )
    assert np.max(np.abs(np.asarray(rubber.ys) - reference["states"][:, :4])) > 1e-2


def _paraboloid_integrals(a, k, rho, momentum, spin):
    """Routh's integrals on z = a rho^2 / 2 (docs/models.md): with mu = sqrt(k / (1 + k)),
    (a L +- mu s) (1 + a^2 rho^2)^(+-mu/2)."""
    mu = np.sqrt(k / (1 + k))
    stretch = 1 + a**2 * rho**2
    return (a * momentum + mu * spin) * stretch ** (mu / 2), (
        a * momentum - mu * spin
    ) * stretch ** (-mu / 2)


def test_routh_integrals_on_a_paraboloid_and_a_cone():
    k, ts = 0.4, np.linspace(0.0, 12.0, 61)
    # Paraboloid z = (x^2 + y^2) / 2 (a = 1), the Cartesian marble.
    ball = sj.RollingBall(sj.Paraboloid(1.0, 1.0), k=k, rolling="marble")
    y0 = np.array([1.0, 0.2, 0.0, 0.6, 0.1])
    traj = sj.simulate(ball, y0, 12.0, ts=ts, **TIGHT)
    rho = np.hypot(traj.x, traj.y)
    momentum = np.asarray(traj.angular_momentum)  # m = 1
    for integral in _paraboloid_integrals(1.0, k, rho, momentum, np.asarray(traj.spin)):
        assert np.ptp(integral) < 1e-9 * np.max(np.abs(integral))
    assert np.ptp(momentum) > 1e-3  # L_z alone is not conserved
    rubber = sj.simulate(sj.RollingBall(sj.Paraboloid(1.0, 1.0), k=k), y0[:4], 12.0, ts=ts)
    broken = _paraboloid_integrals(1.0, k, np.hypot(rubber.x, rubber.y), rubber.angular_momentum, 0)
    assert np.ptp(broken[0]) > 1e-2
    # Cone z = 0.5 rho, the polar marble: L = rho^2 phidot and s - f' L / rho (f' = 0.5).
    cone = sj.RollingSphere(sj.PowerSurface(0.5, 0.0, 1.0), k=k, rolling="marble")
    traj = sj.simulate(cone, np.array([1.0, 0.3, 0.0, 0.8, -0.1]), 12.0, ts=ts, **TIGHT)
    momentum = np.asarray(traj.rho) ** 2 * np.asarray(traj.phidot)
    second = np.asarray(traj.spin) - 0.5 * momentum / np.asarray(traj.rho)
    assert np.ptp(momentum) < 1e-9 and np.ptp(second) < 1e-9
    assert np.ptp(traj.spin) > 1e-2


def test_energy_with_the_spin_term_is_conserved_and_drag_never_raises_it():
    model = sj.RollingBall(SADDLE_LANDSCAPE, k=0.4, rolling="marble")
    y0 = np.array([0.4, 0.1, -0.3, 0.5, 0.3])
    traj = sj.simulate(model, y0, 5.0, num_points=101, **TIGHT)
    energy = np.asarray(traj.energy)
    assert np.ptp(energy) < 1e-9 * np.abs(energy[0])
    spin_energy = 0.4 * np.asarray(traj.spin) ** 2 / 2
    assert np.ptp(spin_energy) > 1e-3  # the spin term is exchanged, not constant
    damped = sj.RollingBall(
        SADDLE_LANDSCAPE, k=0.4, rolling="marble", drag=sj.PowerSeriesDrag((0.05, 0.05)),
        rolling_resistance=0.01,
    )  # fmt: skip
    energy = np.asarray(sj.simulate(damped, y0, 5.0, num_points=101, **TIGHT).energy)
    assert np.all(np.diff(energy) <= 1e-12) and energy[-1] < energy[0] - 1e-3


@pytest.mark.parametrize(
    "surface",
    [
        sj.HeightField(lambda x, y, p: 0.2 * x + 0.1 * y),  # an inclined plane
        sj.HeightField(lambda x, y, p: 1.0 - jnp.sqrt(1.0 - x**2 - y**2)),  # a spherical bowl
    ],
)
def test_on_a_plane_and_in_a_spherical_bowl_marble_and_rubber_agree(surface):
    y0 = np.array([0.3, 0.1, -0.2, 0.4, 0.0])
    ts = np.linspace(0.0, 4.0, 21)
    marble = sj.simulate(sj.RollingBall(surface, rolling="marble"), y0, 4.0, ts=ts, **TIGHT)
    rubber = sj.simulate(sj.RollingBall(surface), y0[:4], 4.0, ts=ts, **TIGHT)
    np.testing.assert_allclose(marble.ys[:, :4], rubber.ys, atol=1e-10)
    assert np.max(np.abs(marble.spin)) < 1e-10


def test_along_a_meridian_and_on_a_circular_orbit_the_spin_stays_zero():
    profile = sj.PowerSurface(0.5, 0.0, 2.0)
    ball = sj.RollingBall(sj.Revolution(profile), rolling="marble")
    meridian = sj.simulate(ball, np.array([1.0, 0.3, 0.0, 0.0, 0.0]), 6.0, num_points=31, **TIGHT)
    assert np.max(np.abs(meridian.spin)) < 1e-12 and np.max(np.abs(meridian.y)) < 1e-12
    polar = sj.RollingSphere(profile, rolling="marble")
    phidot = float(analysis.circular_phidot(polar, 1.2))
    circle = sj.simulate(
        polar, np.array([1.2, 0.0, 0.0, phidot, 0.0]), 20.0, num_points=41, **TIGHT
    )
    assert np.max(np.abs(circle.spin)) < 1e-10 and np.ptp(circle.rho) < 1e-10


def test_the_polar_marble_agrees_with_the_cartesian_marble_on_a_revolution():
    profile = sj.PowerSurface(-0.1, 0.08, -1 / 3)  # special case 6's surface
    polar = sj.RollingSphere(profile, k=0.5, rolling="marble")
    ball = sj.RollingBall(sj.Revolution(profile), k=0.5, rolling="marble")
    ts = np.linspace(0.0, 20.0, 41)
    tp = sj.simulate(polar, np.array([0.5, 0.05, 0.0, 0.3, 0.02]), 20.0, ts=ts, **TIGHT)
    tb = sj.simulate(ball, np.array([0.5, 0.05, 0.0, 0.15, 0.02]), 20.0, ts=ts, **TIGHT)
    for name in ("x", "y", "z", "spin", "energy", "normal_force", "friction_force"):
        np.testing.assert_allclose(getattr(tp, name), getattr(tb, name), atol=1e-9)


@pytest.mark.parametrize(
    "n, y0", [(2.0, (1.0, 0.1, 0.0, 0.5, 0.05)), (1.0, (1.0, 0.2, 0.0, 0.8, -0.1))]
)
def test_marble_quadratures_agree_with_integration(n, y0):
    model = sj.RollingSphere(sj.PowerSurface(0.5, 0.0, n), k=0.4, rolling="marble")
    y0 = np.asarray(y0)
    rho_min, rho_max = analysis.turning_points(model, y0)
    measured = analysis.measure_orbit(model, y0)
    quadrature = {
        "rho_min": rho_min, "rho_max": rho_max, "radial_period": analysis.radial_period(model, y0),
        "apsidal_angle": analysis.apsidal_angle(model, y0),
    }  # fmt: skip
    for key, value in quadrature.items():
        np.testing.assert_allclose(value, measured[key], rtol=1e-6, err_msg=key)
    # The reduction's (L, s) where the orbit turns, against the integrated state there.
    momentum, spin = analysis.reduced_momentum_and_spin(model, y0, rho_min)
    traj = sj.simulate(model, y0, float(measured["radial_period"]), num_points=2001, **TIGHT)
    turn = np.argmin(np.asarray(traj.rho))
    np.testing.assert_allclose(traj.spin[turn], spin, atol=1e-5)
    np.testing.assert_allclose(traj.rho[turn] ** 2 * traj.phidot[turn], momentum, rtol=1e-5)
    # Near-circular orbits: the closed form with the marble's kappa f' (f' - rho psi').
    phidot = analysis.circular_phidot(model, 1.0)
    near = np.array([1.0, 1e-3 * phidot, 0.0, phidot, 0.0])
    expected = analysis.small_oscillation_apsidal_angle(model, 1.0)
    np.testing.assert_allclose(analysis.apsidal_angle(model, near), expected, rtol=1e-6)
    if n == 1.0:  # cone: 2 pi sqrt((1 + f'^2) / (3 + kappa f'^2)), f' = 0.5, kappa = 2/7
        np.testing.assert_allclose(expected, 2 * np.pi * np.sqrt(1.25 / (3 + 0.25 * 2 / 7)))


def test_case_6_a_marble_stays_in_orbit_where_the_rubber_ball_falls_in():
    case = sj.cases.special_case(6)
    marble = sj.RollingSphere(case.model.surface, k=0.5, rolling="marble")
    y0 = np.append(case.y0, 0.0)
    assert analysis.classify(case.model, case.y0) == analysis.Motion.FALLS
    assert analysis.classify(marble, y0) == analysis.Motion.BOUND
    rho_min, rho_max = analysis.turning_points(marble, y0)
    measured = analysis.measure_orbit(marble, y0)
    np.testing.assert_allclose(measured["rho_min"], rho_min, rtol=1e-6)
    np.testing.assert_allclose(measured["rho_max"], rho_max, rtol=1e-6)
    # Case 1's cone: L = 3 and s - f' L / rho = -3 (Routh), so E = 8.7 = 0.7 * 9 / rho^2
    # + 0.2 * 9 (1/rho - 1)^2 + rho has the closed-form roots 0.9 and 3 + 3 sqrt(2).
    one = sj.cases.special_case(1)
    cone = sj.RollingSphere(one.model.surface, k=0.4, rolling="marble")
    turns = analysis.turning_points(cone, np.append(one.y0, 0.0))
    np.testing.assert_allclose(turns, (0.9, 3 + 3 * np.sqrt(2)), rtol=1e-10)
    # The separatrices for a start without spin at rho0 = 0.5: escape checked by integration.
    fall, escape = analysis.critical_phidot(marble, 0.5)
    assert 0.05 < fall < 0.07 and 0.8 < escape < 0.9  # rubber: 0.2260027, 0.8439003
    for factor, motion in ((0.97, analysis.Motion.BOUND), (1.03, analysis.Motion.ESCAPES)):
        assert analysis.classify(marble, np.array([0.5, 0, 0, factor * escape, 0])) == motion
    bound = np.array([0.5, 0.0, 0.0, 0.9 * escape, 0.0])
    np.testing.assert_allclose(
        analysis.measure_orbit(marble, bound)["rho_max"], analysis.turning_points(marble, bound)[1],
        rtol=1e-6,
    )  # fmt: skip


def test_a_sweep_of_marbles_stores_the_spin_and_the_effective_potential_is_refused(tmp_path):
    model = sj.RollingBall(SADDLE_LANDSCAPE, k=0.4, rolling="marble")
    y0s, _ = sj.sweep_grid([0.4, 0.1, -0.3, 0.5, 0.0], {"spin": [-0.2, 0.0, 0.2]}, model=model)
    store = str(tmp_path / "marbles.zarr")
    result = sj.sweep(model, y0s, 2.0, store=store, num_points=5, progress=False)
    assert list(result.status) == [0, 0, 0] and np.shape(result.final) == (3, 5)
    single = sj.simulate(model, y0s[2], 2.0, num_points=2, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(result.final[2], single.y_end, rtol=1e-8, atol=1e-10)
    assert np.all(result.energy_drift < 1e-8)
    again = sj.sweep(model, y0s, 2.0, store=store, num_points=5, progress=False)  # resumed
    np.testing.assert_array_equal(again.final, result.final)
    with pytest.raises(ValueError, match="a marble's L_z is not conserved"):
        analysis.effective_potential(sj.RollingSphere(sj.PowerSurface(), rolling="marble"), 1, 1)


def test_a_model_comparison_picks_the_model_that_generated_the_data():
    surface = sj.Paraboloid(1.0, -0.3)
    ts = np.linspace(0.0, 5.0, 40)
    rng = np.random.default_rng(7)
    y0 = np.array([0.8, 0.0, 0.05, 0.8, 0.0])
    for truth in ("marble", "rubber"):
        model = sj.RollingBall(surface, rolling=truth)
        traj = sj.simulate(model, y0 if truth == "marble" else y0[:4], 5.0, ts=ts)
        observed = np.stack([traj.x, traj.y], -1) + 1e-3 * rng.standard_normal((ts.size, 2))
        fits = {
            name: fit.fit_trajectory(
                sj.RollingBall(surface, rolling=name), y0 if name == "marble" else y0[:4], ts,
                observed, params=("surface.a", "surface.b"), steps=30, progress=False,
            )
            for name in ("rubber", "marble")
        }  # fmt: skip
        comparison = fit.compare_fits(fits)
        assert comparison.best == truth, comparison.table()
        deviations = comparison.deviations({"surface.a": 1.0, "surface.b": -0.3})[truth]
        assert max(abs(d) for d in deviations.values()) < 4
        if truth == "marble":  # the rubber model lands many standard errors from the truth
            assert comparison.decisive
            assert (
                max(abs(d) for d in comparison.deviations({"surface.b": -0.3})["rubber"].values())
                > 4
            )
    with pytest.raises(ValueError, match="at least two fits"):
        fit.compare_fits({"marble": fits["marble"]})

"""Inverse design: gradients against finite differences, recovery from synthetic data, reports."""

import re

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

import spherejax as sj
from spherejax._core.types import STATE_NAMES
from spherejax._fit import orbit_fits, trajectory_fit
from spherejax._fit.optimise import Parametrisation, levenberg_marquardt

TARGET = sj.kepler.KeplerOrbit(10.0, 0.3, 1.0)
WRONG_WELL = sj.RollingSphere(sj.PowerSurface(-0.8, 0.0, -0.9), k=0.0, g=1.0)
# Notebook 04's and the README's sampling of the target, so that they share the compiled steps.
ONE_REVOLUTION = {"revolutions": 1.0, "num_points": 80, "progress": False}


def _sysid_data():
    case = sj.cases.special_case(1, friction=True)
    # The data of notebook 04 and the README, so that their fits share this one's compiled steps.
    t_obs = np.linspace(0.0, 6.0, 60)
    truth = sj.simulate(case.model, case.y0, 6.0, ts=t_obs)
    noise = 1e-4 * np.random.default_rng(0).standard_normal((60, 2))
    xy = np.stack([truth.x, truth.y], axis=-1) + noise
    start = eqx.tree_at(
        lambda m: (m.surface.a, m.drag.coeffs),
        case.model,
        (jnp.asarray(1.05), jnp.asarray([0.015])),
    )
    y0 = np.asarray(case.y0) * (1 + 0.01 * np.array([1, -1, 0, 1])) + np.array([0, 0, 0.01, 0])
    return case, t_obs, xy, start, y0


def _check_gradients(loss, u, forward_loss=None):
    """Reverse (and forward) gradients against central differences, 1e-5 relative."""
    reverse = jax.grad(loss)(u)
    grads = [reverse] + ([jax.jacfwd(forward_loss)(u)] if forward_loss else [])
    for key, value in u.items():
        step = 1e-4 * max(1.0, abs(float(value)))
        up, down = dict(u, **{key: value + step}), dict(u, **{key: value - step})
        central = (float(loss(up)) - float(loss(down))) / (2 * step)
        for grad in grads:
            np.testing.assert_allclose(float(grad[key]), central, rtol=1e-5, err_msg=key)


def _loss(residuals, adjoint):
    return lambda u: 0.5 * jnp.sum(residuals(adjoint)(u) ** 2)


def test_orbit_loss_gradients_match_finite_differences():
    target = sj.kepler.KeplerOrbit(10.0, 0.3, 1.0, periapsis_angle=0.2)
    setup = Parametrisation.build(
        WRONG_WELL, TARGET.periapsis_state(), ("surface.a", "surface.n"), ("phidot",)
    )
    residuals = orbit_fits._orbit_residuals(setup, target, revolutions=0.5, num_points=30)
    forward = _loss(residuals, diffrax.ForwardMode())
    _check_gradients(_loss(residuals, None), setup.initial(), forward)


def test_trajectory_loss_gradients_match_finite_differences():
    _, t_obs, xy, start, y0 = _sysid_data()
    setup = Parametrisation.build(start, y0, ("surface.a", "drag.coeffs", "k"), ("rho", "phi"))
    positions = trajectory_fit._position_residuals(jnp.asarray(t_obs[:25]), jnp.asarray(xy[:25]))
    u = {key: jnp.squeeze(value) for key, value in setup.initial().items()}
    shapes = {key: jnp.shape(value) for key, value in setup.initial().items()}

    def loss(u):
        u = {key: jnp.reshape(value, shapes[key]) for key, value in u.items()}
        return 0.5 * jnp.sum(positions(*setup.unpack(u), None) ** 2)

    _check_gradients(loss, u)


def test_precession_loss_gradients_match_finite_differences():
    surface = sj.FunctionSurface(
        lambda rho, c: -1 / rho + c[0] * rho**-5 + c[1] * rho**-9, jnp.asarray([0.03, -0.02])
    )
    model = sj.RollingSphere(surface, k=0.4, g=1.0)
    setup = Parametrisation.build(model, jnp.asarray([2.0, 0.0, 0.0, 1.0]), ("surface.params",), ())
    residuals = orbit_fits._precession_residuals(setup, (2.0, 6.0), 16)(None)
    u0 = setup.initial()["surface.params"]

    def loss(u):
        return 0.5 * jnp.sum(residuals({"surface.params": jnp.stack([u["c0"], u["c1"]])}) ** 2)

    _check_gradients(loss, {"c0": u0[0], "c1": u0[1]})


def test_kepler_fit_recovers_the_gravity_well():
    result = sj.fit.fit_to_orbit(WRONG_WELL, TARGET.periapsis_state(), TARGET, **ONE_REVOLUTION)
    assert result.converged, result.message
    # k = 0: the Kepler surface of GM = 1 is a = -GM/g = -1, n = -1 (the gravity well).
    np.testing.assert_allclose(result.values["surface.a"], -1.0, atol=1e-3)
    np.testing.assert_allclose(result.values["surface.n"], -1.0, atol=1e-3)
    assert result.history[-1] < 1e-3 * result.history[0]
    assert isinstance(result.model, sj.RollingSphere)


def test_system_identification_recovers_surface_drag_and_state_within_4_sigma():
    case, t_obs, xy, start, y0 = _sysid_data()
    result = sj.fit.fit_trajectory(
        start, y0, t_obs, xy, params=("surface.a", "drag.coeffs"), progress=False
    )
    assert result.converged, result.message
    assert result.degenerate == ()
    truth = {"surface.a": 1.0, "drag.coeffs[0]": 0.01}
    truth.update(zip(STATE_NAMES, np.asarray(case.y0), strict=True))
    fitted = dict(result.values)
    fitted["drag.coeffs[0]"] = fitted.pop("drag.coeffs")[0]
    for name, value in truth.items():
        assert abs(fitted[name] - value) < 4 * result.stderr[name], name
    assert abs(fitted["surface.a"] - 1.0) < 1e-3
    np.testing.assert_allclose(result.noise, 1e-4, rtol=0.2)


def test_degenerate_selection_is_reported_not_given_errors(host_callbacks):
    """Also: a fit's compiled steps hold no host callback, or every process would compile them
    again (20-30 s each)."""
    case, t_obs, xy, _, _ = _sysid_data()
    free = sj.cases.special_case(1).model  # without drag only g / (1 + k) enters
    result = sj.fit.fit_trajectory(
        free,
        case.y0,
        t_obs[:40],
        xy[:40],
        params=("g", "k"),
        fit_y0=False,
        steps=1,
        progress=False,
    )
    assert set(result.degenerate) == {"g", "k"}
    assert np.isnan(result.stderr["g"]) and np.isnan(result.stderr["k"])
    assert "degenerate selection: g, k" in result.message
    assert host_callbacks == []


def test_impossible_target_reports_non_convergence_without_nan():
    # On a = -2 the sphere feels GM = 2 / (1 + k) >= 1.2 for 0 <= k <= 2/3: GM = 1 is out of reach.
    steep = sj.RollingSphere(sj.PowerSurface(-2.0, 0.0, -1.0), k=0.3, g=1.0)
    result = sj.fit.fit_to_orbit(
        steep, TARGET.periapsis_state(), TARGET, params=("k",), steps=30, **ONE_REVOLUTION
    )
    assert not result.converged
    assert "not reached" in result.message or "no convergence" in result.message
    assert np.isfinite(result.loss) and 0 <= result.values["k"] <= 2 / 3


def test_step_limit_is_reported():
    steep = sj.RollingSphere(sj.PowerSurface(-0.05, 0.0, -1.0), k=0.0, g=1.0)
    result = sj.fit.fit_to_orbit(steep, TARGET.periapsis_state(), TARGET, steps=2, **ONE_REVOLUTION)
    assert not result.converged and result.message.startswith("no convergence within 2 steps")
    assert result.verdict is sj.fit.FitVerdict.BUDGET
    # The whole sentence: the budget's, then the statistics the verdict adds.
    budget = (
        r"(: the loss was still falling, by \S+ \(relative\) over the last \d+; allow more steps)?"
    )
    stats = r"; final loss \S+, sigma-hat \S+"
    change = r"(, largest relative parameter change over the last \d+ steps \S+ \(\S+\))?"
    pattern = "no convergence within 2 steps" + budget + stats + change
    assert re.fullmatch(pattern, result.message), result.message
    assert np.isfinite(result.loss) and np.all(np.isfinite(result.y0))


class _Rosenbrock(eqx.Module):
    scale: jax.Array

    def __call__(self, u):
        return jnp.stack([self.scale * (u["y"] - u["x"] ** 2), 1.0 - u["x"]])


def test_the_compiled_loop_takes_optimistixs_steps_and_records_each_loss():
    """The loop against optimistix's own least_squares from the same start: the same number of
    steps and the same minimum (1, 1); the history holds one loss per step, never rising, and a
    step limit cuts it there."""
    residuals, u0 = _Rosenbrock(jnp.asarray(10.0)), {"x": jnp.asarray(-1.2), "y": jnp.asarray(1.0)}
    tolerances = dict(rtol=1e-10, atol=1e-12)
    solution = optx.least_squares(
        lambda u, _: residuals(u), optx.LevenbergMarquardt(**tolerances), u0, max_steps=100,
        throw=False,
    )  # fmt: skip
    out = levenberg_marquardt(residuals, u0, steps=100, progress=False, **tolerances)
    assert out.converged and out.reason == "converged"
    assert out.steps == int(solution.stats["num_steps"]) == len(out.history)
    for name in u0:
        np.testing.assert_allclose(out.u[name], solution.value[name], rtol=1e-12)
        np.testing.assert_allclose(out.u[name], 1.0, rtol=1e-10)
    assert np.all(np.diff(out.history) <= 0) and out.history[-1] < 1e-20
    # optimistix's first step evaluates the start, so the history begins with its loss.
    assert out.history[0] == pytest.approx(0.5 * float(jnp.sum(residuals(u0) ** 2)), rel=1e-12)
    short = levenberg_marquardt(residuals, u0, steps=3, progress=False, **tolerances)
    assert not short.converged and short.reason == "no convergence within 3 steps"
    assert short.steps == 3 and short.history == out.history[:3]


def test_refuses_bad_selections():
    with pytest.raises(ValueError, match="'surface.q' is not a parameter"):
        Parametrisation.build(WRONG_WELL, TARGET.periapsis_state(), ("surface.q",), ())
    with pytest.raises(ValueError, match="must start > 0"):
        flat = sj.RollingSphere(sj.PowerSurface(), g=0.0)
        Parametrisation.build(flat, TARGET.periapsis_state(), ("g",), ())
    with pytest.raises(ValueError, match="fit_y0 names"):
        Parametrisation.build(WRONG_WELL, TARGET.periapsis_state(), (), ("speed",))


def test_zero_precession_design_matches_the_analytic_profile():
    """z = -1/rho + c1 rho^-5 + c2 rho^-9 on [2, 6]; exact answer f' = sqrt(2 / (1 + (rho/R)^4))."""
    surface = sj.FunctionSurface(
        lambda rho, c: -1 / rho + c[0] * rho**-5 + c[1] * rho**-9, jnp.asarray([0.01, -0.01])
    )
    model = sj.RollingSphere(surface, k=0.4, g=1.0)
    result = sj.fit.fit_closed_orbits(model, (2.0, 6.0), params=("surface.params",), progress=False)
    assert result.converged, result.message
    radii = np.linspace(2.0, 6.0, 50)
    angle = np.asarray(sj.analysis.small_oscillation_apsidal_angle(result.model, radii))
    kepler = np.asarray(sj.analysis.small_oscillation_apsidal_angle(model, radii))  # near 1/rho
    # Two terms leave the series' next term, (R/rho)^12 ~ 1e-5 of f' at rho = 2, unfitted.
    assert np.max(np.abs(angle / (2 * np.pi) - 1)) < 1e-3 * np.max(np.abs(kepler / (2 * np.pi) - 1))
    # Far out f' -> 1/rho^2 = sqrt(2) R^2 / rho^2, so R^2 = 1/sqrt(2).
    analytic = np.sqrt(2 / (1 + radii**4 / 0.5))
    slope = np.asarray(jax.vmap(result.model.surface.slope)(jnp.asarray(radii)))
    np.testing.assert_allclose(slope, analytic, rtol=1e-4)
    # The series of the analytic profile: c1 = R^4 / 10 = 1/20, c2 = -R^8 / 24 = -1/96.
    np.testing.assert_allclose(result.values["surface.params"], [1 / 20, -1 / 96], rtol=0.05)


def test_refuses_observation_times_out_of_order():
    case = sj.cases.special_case(1)
    for times in ([0.0, 2.0, 1.0], [-1.0, 0.0, 1.0], [0.0, np.nan, 1.0], []):
        xy = np.zeros((len(times), 2))
        with pytest.raises(ValueError, match="t_obs must be finite, non-decreasing"):
            sj.fit.fit_trajectory(case.model, case.y0, np.asarray(times), xy, progress=False)

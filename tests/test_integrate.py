"""simulate(): accuracy against scipy, invariants, batching, jit and grad, and status reporting."""

import subprocess
import sys

import diffrax
import jax
import jax.extend.core
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import closed_form_energy, scipy_event_time, scipy_reference

import spherejax as sj
from spherejax import Status

TIGHT = {"rtol": 1e-12, "atol": 1e-14}


def _paper_params(case):
    surface, model = case.model.surface, case.model
    coeffs = () if model.drag is None else tuple(np.asarray(model.drag.coeffs))
    params = [float(v) for v in (surface.a, surface.h, surface.n, model.k, model.g)]
    return params, coeffs


@pytest.mark.parametrize(
    "name, friction", [(1, False), (3, False), (4, False), (6, False), (2, True), (4, True)]
)
def test_short_solves_agree_with_scipy_dop853(name, friction):
    # (Case 5 lifts off at t = 0.35: tests/test_contact.py compares that with scipy.)
    case = sj.cases.special_case(name, friction=friction)
    ts = np.linspace(0.0, 10.0, 41)
    traj = sj.simulate(case.model, case.y0, 10.0, ts=ts, **TIGHT)
    params, coeffs = _paper_params(case)
    reference = scipy_reference(case.y0, ts, *params, coeffs=coeffs)
    assert traj.status == Status.SUCCESS
    scale = np.max(np.abs(reference), axis=0)
    np.testing.assert_allclose(traj.ys, reference, rtol=0, atol=1e-9 * np.max(scale))


def test_energy_and_angular_momentum_conserved_over_1000_s():
    case = sj.cases.special_case(1)
    traj = sj.simulate(case.model, case.y0, 1000.0, num_points=2001, **TIGHT)
    assert traj.status == Status.SUCCESS
    energy, lz = np.asarray(traj.energy), np.asarray(traj.angular_momentum)
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-9
    assert np.max(np.abs(lz / lz[0] - 1)) < 1e-9
    # The energy is also the closed form of eqs. (9), (11), (12).
    params, _ = _paper_params(case)
    np.testing.assert_allclose(energy, closed_form_energy(np.asarray(traj.ys), *params), rtol=1e-13)


def test_drag_never_raises_the_energy():
    for name in ("1", "2", "4"):
        case = sj.cases.special_case(name, friction=True)
        traj = sj.simulate(case.model, case.y0, case.t1, num_points=3001)
        assert traj.status == Status.SUCCESS
        energy = np.asarray(traj.energy)
        assert np.all(np.diff(energy) <= 1e-10 * np.abs(energy[:-1]))
        assert energy[-1] < energy[0]


def test_batch_equals_one_by_one():
    case = sj.cases.special_case(1)
    y0s = case.y0 + jnp.array([[0.0, 0.0, 0.0, 0.0], [0.1, -0.2, 0.0, 0.3], [-0.2, 0.5, 1.0, -0.5]])
    batch = sj.simulate(case.model, y0s, 30.0, num_points=51)
    assert batch.rho.shape == (3, 51) and batch.status.shape == (3,) and batch.y_end.shape == (3, 4)
    for i in range(3):
        single = sj.simulate(case.model, y0s[i], 30.0, num_points=51)
        np.testing.assert_allclose(batch.ys[i], single.ys, rtol=1e-13, atol=1e-14)
        assert int(batch.num_steps[i]) == int(single.num_steps)


def test_jit_and_grad_through_simulate():
    case = sj.cases.special_case(3)

    def final_rho(a, y0):
        model = sj.RollingSphere(sj.PowerSurface(a, 2.0, 2.0), k=0.01, g=1.0)
        return sj.simulate(model, y0, 5.0, num_points=2, **TIGHT).rho[-1]

    jitted = jax.jit(final_rho)
    np.testing.assert_allclose(jitted(1.0, case.y0), final_rho(1.0, case.y0), rtol=1e-13)
    grad_a, grad_y0 = jax.grad(final_rho, argnums=(0, 1))(1.0, case.y0)
    eps = 1e-5
    fd_a = (final_rho(1.0 + eps, case.y0) - final_rho(1.0 - eps, case.y0)) / (2 * eps)
    np.testing.assert_allclose(grad_a, fd_a, rtol=1e-5)
    e1 = jnp.array([0.0, 1.0, 0.0, 0.0]) * eps
    fd_rhodot = (final_rho(1.0, case.y0 + e1) - final_rho(1.0, case.y0 - e1)) / (2 * eps)
    np.testing.assert_allclose(grad_y0[1], fd_rhodot, rtol=1e-5)


def test_max_steps_is_reported_and_later_samples_are_nan():
    case = sj.cases.special_case(1)
    traj = sj.simulate(case.model, case.y0, 100.0, num_points=101, max_steps=20)
    assert traj.status == Status.MAX_STEPS
    assert 0 < float(traj.t_end) < 100.0 and int(traj.num_steps) == 20
    reached = np.asarray(traj.t) <= float(traj.t_end)
    assert np.all(np.isfinite(traj.ys[reached])) and np.all(np.isnan(traj.ys[~reached]))
    assert "MAX_STEPS" in traj.message and "max_steps" in traj.message
    with pytest.raises(sj.SimulationError, match="MAX_STEPS"):
        sj.simulate(case.model, case.y0, 100.0, num_points=101, max_steps=20, throw=True)


def test_leaving_an_undeclared_domain_is_nonfinite():
    # A cone that ends at rho = 2 without telling the simulator: the field turns NaN there.
    surface = sj.FunctionSurface(lambda rho, p: jnp.where(rho < 2.0, -rho, jnp.nan))
    model = sj.RollingSphere(surface, k=0.4, g=1.0)
    traj = sj.simulate(model, jnp.array([1.0, 0.5, 0.0, 0.0]), 10.0, num_points=101)
    assert traj.status == Status.NONFINITE
    assert 1.0 < float(traj.t_end) < 10.0
    assert np.all(np.isfinite(traj.y_end)) and float(traj.y_end[0]) < 2.0
    assert np.all(np.isnan(traj.ys[np.asarray(traj.t) > float(traj.t_end)]))


def test_invalid_inputs_raise_unbatched_and_are_flagged_in_batches():
    case = sj.cases.special_case(6)  # fractional n: defined for rho > h = 0.08 only
    with pytest.raises(ValueError, match="not a valid initial state"):
        sj.simulate(case.model, jnp.array([0.05, 0.0, 0.0, 0.2]), 1.0)
    y0s = jnp.stack([case.y0, jnp.array([0.05, 0.0, 0.0, 0.2]), jnp.array([jnp.nan, 0, 0, 0])])
    batch = sj.simulate(case.model, y0s, 5.0, num_points=11)
    assert list(np.asarray(batch.status)) == [Status.SUCCESS, Status.INVALID_INPUT] * 1 + [
        Status.INVALID_INPUT
    ]
    assert np.all(np.isnan(batch.ys[1:])) and np.all(np.isfinite(batch.ys[0]))
    single = sj.simulate(case.model, case.y0, 5.0, num_points=11)
    np.testing.assert_array_equal(batch.ys[0], single.ys)
    assert "2 INVALID_INPUT" in batch.message


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"y0": jnp.zeros(3)}, "shape"),
        ({"t1": 0.0}, "greater than t0"),
        ({"rtol": 0.0}, "rtol must lie"),
        ({"rtol": 1e-17}, "cannot be honoured"),
        ({"ts": jnp.array([0.0, 2.0, 1.0])}, "non-decreasing"),
        ({"num_points": 1}, "at least 2"),
        ({"max_steps": 0}, "positive"),
    ],
)
def test_argument_errors(kwargs, match):
    case = sj.cases.special_case(1)
    arguments = {"y0": case.y0, "t1": 1.0, **kwargs}
    y0, t1 = arguments.pop("y0"), arguments.pop("t1")
    with pytest.raises(ValueError, match=match):
        sj.simulate(case.model, y0, t1, **arguments)


def test_user_event_stops_at_the_root():
    case = sj.cases.special_case(1)
    traj = sj.simulate(
        case.model, case.y0, 50.0, events=[lambda t, y, model: y[2] - np.pi], **TIGHT
    )
    assert traj.status == Status.EVENT and "user event 0 changed sign" in traj.message.lower()
    np.testing.assert_allclose(traj.y_end[2], np.pi, rtol=1e-10)
    # The same crossing, located on scipy's dense output.
    params, _ = _paper_params(case)
    root = scipy_event_time(case.y0, 50.0, lambda t, y: y[2] - np.pi, *params)
    np.testing.assert_allclose(traj.t_end, root, rtol=1e-9)


def test_float32_at_a_float64_tolerance_raises():
    code = (
        "import spherejax as sj\n"
        "case = sj.cases.special_case(1)\n"
        "try:\n"
        "    sj.simulate(case.model, case.y0, 1.0)\n"
        "except ValueError as error:\n"
        "    print('raised:', error)\n"
        "t = sj.simulate(case.model, case.y0, 1.0, rtol=1e-4, atol=1e-6)\n"
        "print(t.ys.dtype, int(t.status))\n"
    )
    env = {"JAX_ENABLE_X64": "0", "JAX_PLATFORMS": "cpu", "PATH": ""}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert "raised: rtol=1e-10 cannot be honoured in float32" in out.stdout
    assert "float32 0" in out.stdout


def _primitives(jaxpr) -> set[str]:
    names = set()
    for eqn in jaxpr.eqns:
        names.add(eqn.primitive.name)
        for sub in jax.extend.core.jaxprs_in_params(eqn.params):
            names |= _primitives(sub)
    return names


def test_a_solve_holds_no_host_callback_so_the_persistent_cache_keeps_it():
    # JAX writes no compiled function that holds a host callback to its persistent cache, and
    # diffrax's checks of saveat.ts are equinox's run-time checks, which are callbacks: the
    # suite, as the command, turns them off (EQX_ON_ERROR=off; simulate checks ts itself).
    case = sj.cases.special_case(6)
    jaxpr = jax.make_jaxpr(lambda y: sj.simulate(case.model, y, 5.0, num_points=11).ys)(case.y0)
    assert not [name for name in _primitives(jaxpr.jaxpr) if "callback" in name]
    # Nor does a forward derivative through its stops' root find (optimistix's implicit
    # derivative, whose linear solve raises by default): a user's jax.jvp is cached too.

    def final(y):
        return sj.simulate(case.model, y, 5.0, num_points=2, adjoint=diffrax.ForwardMode()).y_end

    module = jax.jit(lambda y, t: jax.jvp(final, (y,), (t,))).lower(case.y0, case.y0).as_text()
    assert "callback" not in module
    with pytest.raises(ValueError, match="non-decreasing"):
        sj.simulate(case.model, case.y0, 5.0, ts=jnp.array([0.0, 2.0, 1.0]))

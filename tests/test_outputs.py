"""Data leaves the tool: a Trajectory as xarray (and pandas), with units and the model."""

import equinox as eqx
import numpy as np

import spherejax as sj


def test_to_xarray_has_every_quantity_with_units_and_the_model():
    case = sj.cases.special_case(5)
    traj = sj.simulate(case.model, case.y0, 1.0, num_points=11)
    data = traj.to_xarray()
    assert set(case.model.observables) <= set(data.data_vars)
    assert data["energy"].attrs["units"] == "J" and data["t"].attrs["units"] == "s"
    assert data.attrs["surface.n"] == -1.0 and data.attrs["k"] == 0.0
    assert int(data["status"]) == sj.Status.LIFTOFF and "LIFTOFF" in data.attrs["message"]
    np.testing.assert_array_equal(data["normal_force"].values, np.asarray(traj.normal_force))
    frame = data.to_dataframe()
    assert len(frame) == 11 and "angular_momentum" in frame.columns


def test_a_batch_exports_one_status_per_trajectory():
    case = sj.cases.special_case(1)
    batch = sj.simulate(case.model, np.stack([case.y0, case.y0 * 1.1]), 1.0, num_points=5)
    data = batch.to_xarray()
    assert data["rho"].dims == ("trajectory", "t") and data["status"].dims == ("trajectory",)
    assert list(batch.observables()) == ["t", *case.model.observables]


def test_observables_are_the_models_methods_at_each_sample():
    """A trajectory computes its observables in one compiled function: they are what the
    model's methods give one state at a time (a property, `x`, and a model's own)."""
    trap = sj.RollingBall(sj.Rotating(sj.Paraboloid(1.0, -0.3), 1.0), rolling="marble")
    y0 = np.array([0.1, 0.0, 0.05, 0.1, 0.02, 0.0])
    traj = sj.simulate(trap, np.stack([y0, 1.1 * y0]), 1.0, num_points=2)
    states = np.asarray(traj.ys).reshape(-1, 6)
    for name, of_one in (("energy", trap.energy), ("jacobi_integral", trap.jacobi_integral),
                         ("x", lambda y: trap.position(y)[0])):  # fmt: skip
        expected = np.array([eqx.filter_jit(of_one)(y) for y in states]).reshape(2, 2)
        np.testing.assert_allclose(getattr(traj, name), expected, rtol=1e-13, err_msg=name)

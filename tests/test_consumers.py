"""Every consumer works for every model kind, or says which model it needs.

A matrix over model kinds (the polar rubber and marble models, RollingBall on a HeightField, a
Paraboloid, a Revolution and a GridSurface, rubber and marble, radius 0 and > 0, a Rotating
surface, and a ContactBall that falls and bounces) and consumers (each figure of
spherejax.plot, to_xarray with .to_netcdf and .to_dataframe, `simulate --out .csv/.npz/.nc`,
outcome_counts, sweep_map, fit_diagnostics).
Each call produces its output or raises a ValueError naming the model it needs. One short solve
and one tiny sweep per model, computed once and shared by every consumer.
"""

import json

import numpy as np
import pytest
from helpers import bowl_grid

import spherejax as sj
from spherejax import cli, plot
from spherejax.fit import FitResult

T1, NUM_POINTS = 1.0, 20


def _kinds(tmp):
    """name -> (model, y0, the config file's tables or None where a config cannot say it)."""
    bowl = sj.PowerSurface(0.5, 0.0, 2.0)
    grid_file = tmp / "grid.npz"
    np.savez(grid_file, **dict(zip("xyz", bowl_grid(), strict=True)))
    power = {"surface": {"kind": "power", "a": 0.5, "h": 0.0, "n": 2.0}}
    revolution = {"surface": {"kind": "revolution", "a": 0.5, "h": 0.0, "n": 2.0}}
    return {
        "polar rubber": (sj.RollingSphere(bowl), [1.0, 0.0, 0.0, 0.8], power),
        "polar marble": (
            sj.RollingSphere(bowl, rolling="marble"),
            [1.0, 0.0, 0.0, 0.8, 0.1],
            power | {"sphere": {"rolling": "marble"}},
        ),
        "height field rubber r=0": (
            sj.RollingBall(sj.HeightField(lambda x, y, p: p[0] * (x**2 + 0.5 * y**2), (0.25,))),
            [1.0, 0.0, 0.0, 0.8],
            None,
        ),
        "paraboloid marble r>0": (
            sj.RollingBall(sj.Paraboloid(0.5, 0.3), radius=0.1, rolling="marble"),
            [1.0, 0.0, 0.0, 0.8, 0.05],
            {
                "surface": {"kind": "paraboloid", "a": 0.5, "b": 0.3},
                "sphere": {"radius": 0.1, "rolling": "marble"},
            },
        ),
        "revolution rubber r>0": (
            sj.RollingBall(sj.Revolution(bowl), radius=0.05),
            [1.0, 0.0, 0.0, 0.8],
            revolution | {"sphere": {"radius": 0.05}},
        ),
        "grid marble r=0, leaves the map": (
            sj.RollingBall(sj.GridSurface(*bowl_grid()), rolling="marble"),
            [1.0, 1.5, 0.0, 0.0, 0.0],
            {"surface": {"kind": "grid", "file": str(grid_file)}, "sphere": {"rolling": "marble"}},
        ),
        "rotating rubber": (
            sj.RollingBall(sj.Rotating(sj.Paraboloid(1.0, -0.3), 1.0)),
            [0.1, 0.0, 0.05, 0.1, 0.0],
            {"surface": {"kind": "paraboloid", "a": 1.0, "b": -0.3, "omega": 1.0}},
        ),
        "contact marble r>0, falls and bounces": (
            sj.ContactBall(sj.Paraboloid(0.5, 0.3), radius=0.1, mu_static=0.3, restitution=0.5),
            [1.0, 0.0, 0.45, 0.0, 0.8, 0.0, 0.0, 0.0, 0.0],
            {
                "surface": {"kind": "paraboloid", "a": 0.5, "b": 0.3},
                "sphere": {"model": "contact", "radius": 0.1, "mu_static": 0.3, "restitution": 0.5},
            },
        ),
    }


KINDS = [
    "polar rubber",
    "polar marble",
    "height field rubber r=0",
    "paraboloid marble r>0",
    "revolution rubber r>0",
    "grid marble r=0, leaves the map",
    "rotating rubber",
    "contact marble r>0, falls and bounces",
]


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """name -> (model, y0, config, trajectory, sweep of two rows), each solved on first use."""
    tmp = tmp_path_factory.mktemp("consumers")
    kinds, cache = _kinds(tmp), {}

    def get(name):
        if name not in cache:
            model, y0, config = kinds[name]
            traj = sj.simulate(model, np.asarray(y0), T1, num_points=NUM_POINTS)
            y0s = np.stack([y0, np.asarray(y0) * 0.9])
            sweep = sj.sweep(model, y0s, T1, progress=False, num_points=NUM_POINTS)
            cache[name] = model, np.asarray(y0), config, traj, sweep
        return cache[name]

    return get


def _needs_model(call, model="sj.Rolling"):
    """Run a consumer: its output, or None where it raised a ValueError naming a model."""
    try:
        return call()
    except ValueError as error:
        assert "needs" in str(error) and model in str(error), str(error)
        return None


FIGURES = ("orbit_xy", "trajectory_3d", "coordinates", "energies", "normal_force")
"""The figures of every model; `contact_modes` needs a model with contact modes."""


@pytest.mark.parametrize("name", KINDS)
def test_every_figure_and_export(name, solved, tmp_path):
    model, y0, _, traj, _ = solved(name)
    for figure in FIGURES:
        assert getattr(plot, figure)(traj).axes, figure
    potential = _needs_model(lambda: plot.effective_potential(model, y0))
    assert (potential is not None) == (model.polar and not model.has_spin)
    modes = _needs_model(lambda: plot.contact_modes(traj), "sj.ContactBall")
    assert (modes is not None) == (model.event_capacity > 0)
    plot.animate(traj, tmp_path / "run.gif", frames=2)
    assert (tmp_path / "run.gif").stat().st_size > 0
    data = traj.to_xarray()
    data.to_netcdf(tmp_path / "run.nc")
    frame = data.to_dataframe()
    assert len(frame) == NUM_POINTS and set(model.observables) <= set(frame.columns)
    assert "centre" in data["x"].attrs["long_name"] or model.polar
    if not model.polar:  # the contact point and its rates, named for what they are
        np.testing.assert_allclose(data["contact_x"], np.asarray(traj.contact)[:, 0])
    if "xdot" in model.state_names and not model.polar:
        np.testing.assert_allclose(data["contact_x"], np.asarray(traj.ys)[:, 0])
        assert "contact" in data["xdot"].attrs["long_name"]


@pytest.mark.parametrize("name", KINDS)
def test_outcomes_and_sweep_map(name, solved):
    model, _, _, traj, sweep = solved(name)
    counts = sweep.outcome_counts(model)
    assert sum(counts.values()) == 2
    figure = plot.sweep_map([0.0, 1.0], [0.0], sweep, model=model)
    assert figure.axes
    status = sj.Status(int(traj.status))
    if status != sj.Status.SUCCESS:
        assert model.outcome_words[status] in plot.status_line(traj)


def test_leaving_a_height_map_outwards_is_not_falling_in(solved):
    model, _, _, traj, sweep = solved("grid marble r=0, leaves the map")
    assert int(traj.status) == sj.Status.SINGULAR
    assert "falls in" not in sweep.outcome_counts(model)
    assert "leaves the domain" in plot.status_line(traj)


@pytest.mark.parametrize("name", [n for n in KINDS if n != "height field rubber r=0"])
def test_the_command_writes_every_sample_format(name, solved, tmp_path):
    model, y0, config, _, _ = solved(name)
    tables = dict(config)
    tables["initial"] = dict(zip(model.state_names, map(float, y0), strict=True))
    tables["run"] = {"t1": T1, "num_points": NUM_POINTS}
    lines = []
    for table, values in tables.items():
        lines.append(f"[{table}]")
        lines += [f"{key} = {json.dumps(value)}" for key, value in values.items()]
    path = tmp_path / "run.toml"
    path.write_text("\n".join(lines) + "\n")
    for suffix in (".csv", ".npz", ".nc"):
        out = tmp_path / f"run{suffix}"
        assert cli.main(["simulate", str(path), "--json", "--out", str(out)]) == 0
        assert out.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["run.toml", "run.csv", "run.npz", "run.nc"]
    )  # no partial file


@pytest.mark.parametrize("name", ["polar rubber", "paraboloid marble r>0", "rotating rubber"])
def test_fit_diagnostics(name, solved):
    model, y0, _, traj, _ = solved(name)
    result = FitResult(
        model=model, y0=y0, values={"k": np.asarray(0.4)}, loss=0.0, history=[1.0, 0.5],
        steps=2, converged=True, message="given",
    )  # fmt: skip
    xy = np.stack([np.asarray(traj.x), np.asarray(traj.y)], axis=1)
    keep = np.all(np.isfinite(xy), axis=1)
    figure = plot.fit_diagnostics(result, t_obs=np.asarray(traj.t)[keep], xy_obs=xy[keep])
    assert len(figure.axes) == 2


def test_sweep_grid_without_a_model_refuses_other_models_state_names():
    with pytest.raises(ValueError, match="pass model= to name the state"):
        sj.sweep_grid([1.0, 0.0, 0.0, 0.8], {"x": [0.5, 1.0]})
    ball = sj.RollingBall(sj.Paraboloid(0.5, 0.3))
    y0s, params = sj.sweep_grid([1.0, 0.0, 0.0, 0.8], {"x": [0.5, 1.0]}, model=ball)
    np.testing.assert_array_equal(y0s[:, 0], [0.5, 1.0])
    assert params == {}


def test_fit_names_are_parameter_paths():
    """stderr's names ("surface.params[0]", "drag.coeffs[1]") are paths that params= takes."""
    from spherejax._models.params import get_parameter, with_parameters

    field = sj.HeightField(lambda x, y, p: p[0] * x**2 + p[1] * y**2, params=np.array([0.2, 0.3]))
    model = sj.RollingBall(field, drag=sj.PowerSeriesDrag((0.01, 0.02)))
    assert float(get_parameter(model, "surface.params[1]")) == 0.3
    changed = with_parameters(model, {"surface.params[1]": 0.7, "drag.coeffs[0]": 0.5})
    np.testing.assert_array_equal(changed.surface.params, [0.2, 0.7])
    np.testing.assert_array_equal(changed.drag.coeffs, [0.5, 0.02])
    with pytest.raises(ValueError, match="not a parameter"):
        get_parameter(model, "surface.params[2]")

"""The `spherejax` command: each subcommand, each sample config, each class of config error."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pandas
import pytest
import xarray

import spherejax
from spherejax import cli

EXAMPLES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "examples")


@pytest.fixture()
def examples(tmp_path):
    shutil.copytree(EXAMPLES, tmp_path / "examples")
    return tmp_path / "examples"


def _json(capsys):
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def test_reproduce_writes_every_figure_and_the_summary(tmp_path):
    out = tmp_path / "figures"
    assert (
        cli.main(["reproduce", "--out", str(out), "--t-scale", "0.01", "--num-points", "201"]) == 0
    )
    summary = (out / "summary.md").read_text()
    rows = [line for line in summary.splitlines() if line.startswith("| ") and "---" not in line]
    assert len(rows) == 1 + 8 + 6 + 6  # header, cases 1-7 and 1a, six with drag, six orbits
    assert "falls in at t = 13.4998 s; the paper says fully stable" in summary
    assert len(list(out.glob("*.png"))) == 8 * 2 + 6 * 3 + 6 + 2
    assert (out / "case5_drag_normal_force.png").stat().st_size > 10_000


def test_simulate_a_case_with_every_output(tmp_path, capsys):
    argv = ["simulate", "--case", "5", "--t1", "1", "--json", "--num-points", "101"]
    argv += ["--out", str(tmp_path / "run.csv"), "--plot", str(tmp_path / "run.png")]
    argv += ["--animate", str(tmp_path / "run.gif")]
    assert cli.main(argv) == 0  # a lift-off is a result
    summary = _json(capsys)
    assert summary["status"].startswith("LIFTOFF at t = 0.35076")
    # Samples follow the solution up to the lift-off, and the CSV has a plain header of every
    # quantity, so pandas reads it as it is.
    table = pandas.read_csv(tmp_path / "run.csv")
    observables = spherejax.RollingSphere(spherejax.PowerSurface()).observables
    assert list(table.columns) == ["t", *observables]
    assert len(table) == 101 and np.all(np.isfinite(table.to_numpy()))
    assert table["t"].iloc[-1] == pytest.approx(0.3507654, abs=1e-6)
    assert (tmp_path / "run.png").stat().st_size > 10_000
    gif = (tmp_path / "run.gif").read_bytes()
    assert gif[:3] == b"GIF" and len(gif) < 2_000_000


@pytest.mark.parametrize("suffix", [".npz", ".nc"])
def test_simulate_writes_npz_and_netcdf_with_every_quantity(tmp_path, capsys, suffix):
    out = tmp_path / f"run{suffix}"
    argv = ["simulate", "--case", "1", "--t1", "2", "--num-points", "21", "--out", str(out)]
    assert cli.main(argv) == 0
    if suffix == ".npz":
        data = np.load(out, allow_pickle=False)
        observables = spherejax.RollingSphere(spherejax.PowerSurface()).observables
        assert set(data.files) >= {"t", *observables, "status", "t_end"}
        energy = data["energy"]
    else:
        data = xarray.open_dataset(out)
        assert data["normal_force"].attrs["units"] == "N" and data.attrs["surface.n"] == 1.0
        energy = data["energy"].values
    assert np.ptp(energy) < 1e-9 * abs(energy[0])  # case 1 conserves its energy


BAD_VALUES = {
    "negative t1": (["simulate", "--case", "1", "--t1", "-5"], "--t1: must be a finite number > 0"),
    "one sample": (["simulate", "--case", "1", "--num-points", "1"], "must be an integer >= 2"),
    "negative t-scale": (["reproduce", "--t-scale", "-1"], "--t-scale: must be a finite number"),
    "unknown output": (["simulate", "--case", "1", "--out", "run.txt"], ".csv, .npz, .nc"),
    "missing folder": (["simulate", "--case", "1", "--plot", "no/such/f.png"], "does not exist"),
}


def _exit_code(argv) -> int:
    """The command's exit code, whether argparse exits or main returns."""
    try:
        return cli.main(argv)
    except SystemExit as exit_info:
        return exit_info.code


@pytest.mark.parametrize("kind", BAD_VALUES)
def test_bad_options_exit_2_with_one_line(capsys, kind):
    argv, message = BAD_VALUES[kind]
    assert _exit_code(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err, err


def test_version(capsys):
    assert _exit_code(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"spherejax {spherejax.__version__}"


def test_a_solve_that_gives_up_exits_1_without_statistics(tmp_path, capsys):
    path = tmp_path / "long.toml"
    path.write_text("[surface]\na = 1\n[initial]\nrho = 1\nphidot = 3\n[run]\nt1 = 1e9\n")
    with path.open("a") as f:
        f.write("max_steps = 50\n")
    assert cli.main(["simulate", str(path), "--json"]) == 1
    captured = capsys.readouterr()
    report = json.loads(captured.out.strip().splitlines()[-1])
    assert report["status"].startswith("MAX_STEPS") and report["num_steps"] == 50
    assert "rho_min" not in report and "energy_drift_relative" not in report
    assert "[run] max_steps" in captured.err and captured.err.count("\n") == 1


def test_sweep_refuses_a_scheduler_it_cannot_reach_in_one_line(examples, capsys):
    config = str(examples / "separatrix_sweep.toml")
    assert cli.main(["sweep", config, "--scheduler", "no scheduler here"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--scheduler no scheduler here: no Dask scheduler" in err


def test_simulate_the_sample_config(examples, capsys, tmp_path):
    out = tmp_path / "case6.npz"
    assert cli.main(["simulate", str(examples / "case6.toml"), "--json", "--out", str(out)]) == 0
    assert _json(capsys)["status"].startswith("SINGULAR at t = 13.4997")
    assert int(np.load(out)["status"]) == 3


def test_sweep_sample_config_resumes_from_its_store(examples, capsys, tmp_path):
    config = examples / "separatrix_sweep.toml"
    plot = tmp_path / "map.png"
    assert cli.main(["sweep", str(config), "--no-progress", "--plot", str(plot)]) == 0
    first = _json(capsys)
    assert first["rows"] == 96 and (examples / "separatrix.zarr" / "zarr.json").exists()
    outcomes, statuses = first["outcomes"], first["statuses"]
    assert (
        outcomes["falls in"] == statuses["SINGULAR"]
        and outcomes["lifts off"] == statuses["LIFTOFF"]
    )
    assert (
        outcomes["bound"] + outcomes["escapes"] == statuses["SUCCESS"] and outcomes["escapes"] > 0
    )
    assert plot.stat().st_size > 10_000
    assert cli.main(["sweep", str(config), "--no-progress"]) == 0
    assert _json(capsys) == first
    # The store opens in xarray with the swept axes as coordinates, and units.
    store = xarray.open_zarr(examples / "separatrix.zarr", consolidated=False)
    assert {"rho0", "phidot0"} <= set(store["status"].coords)
    assert store["rho_min"].attrs["units"] == "m" and store["rho0"].attrs["units"] == "m"
    # The commonest edit, a new t1, is refused in the config's own words (TOML), in one line.
    config.write_text(config.read_text().replace("t1 = 60.0", "t1 = 30.0"))
    assert cli.main(["sweep", str(config), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "set resume = false in [sweep]" in err and "t1" in err, err
    config.write_text(
        config.read_text().replace("chunk_size = 64", "chunk_size = 64\nresume = false")
    )
    assert cli.main(["sweep", str(config), "--no-progress"]) == 0


@pytest.mark.parametrize("name", ["kepler_fit.toml", "trajectory_fit.toml"])
def test_fit_sample_configs(examples, capsys, name, tmp_path):
    plot, saved = tmp_path / "fit.png", tmp_path / "fit.sjz"
    argv = ["fit", str(examples / name), "--no-progress", "--plot", str(plot)]
    assert cli.main([*argv, "--save", str(saved)]) == 0
    report = _json(capsys)
    assert report["converged"] and plot.stat().st_size > 10_000
    fit = spherejax.load(saved)  # the fit itself, as the report gives it
    assert fit.verdict.name == report["verdict"] and fit.loss == report["loss"]
    assert {k: np.asarray(v).tolist() for k, v in fit.values.items()} == report["values"]
    if name == "kepler_fit.toml":
        assert abs(report["values"]["surface.a"] + 1) < 1e-3
    else:
        assert abs(report["values"]["surface.a"] - 1) < 4 * report["stderr"]["surface.a"]


BASE_CONFIG = {"surface": "a = 1", "initial": "rho = 1.0\nphidot = 1.0", "run": "t1 = 1.0"}
BAD_CONFIGS = {
    "unknown key": (
        {"surface": "a = 1\nq = 2"},
        "unknown key surface.q; allowed: kind, a, h, n, b, file",
    ),
    "unknown surface kind": ({"surface": 'kind = "cone"'}, "surface.kind = 'cone' must be"),
    "a key of another kind": (
        {"surface": 'kind = "paraboloid"\na = 1\nn = 2'},
        "surface.n does not apply to [surface] kind = 'paraboloid'; it takes a, b",
    ),
    "a state of another model": (
        {"surface": 'kind = "paraboloid"\na = 1'},
        "initial.rho does not apply to [surface] kind = 'paraboloid'; its state is x, xdot",
    ),
    "a rubber ball's spin": (
        {"initial": "rho = 1.0\nphidot = 1.0\nspin = 0.1"},
        'its state is rho, rhodot, phi, phidot (a spin needs [sphere] rolling = "marble")',
    ),
    "unknown rolling": (
        {"sphere": 'rolling = "glass"'},
        'sphere.rolling = \'glass\' must be "rubber" or "marble"',
    ),
    "negative radius": ({"sphere": "radius = -1"}, "sphere.radius = -1 must be a finite number"),
    "radius of the point model": ({"sphere": "radius = 0.1"}, "sphere.radius needs a ball"),
    "missing height map": (
        {"surface": 'kind = "grid"\nfile = "none.npz"', "initial": "x = 0.1"},
        "surface.file none.npz: ",
    ),
    "ragged height map": (
        {"surface": 'kind = "grid"\nfile = "ragged.csv"', "initial": "x = 0.1"},
        "do not cover a rectilinear grid",
    ),
    "wrong type": ({"surface": 'a = "x"'}, "surface.a = 'x' must be a finite number"),
    "invalid value": ({"sphere": "m = -1"}, "sphere.m = -1 must be a finite number > 0"),
    "not finite": ({"initial": "rho = 1.0\nphidot = nan"}, "initial.phidot = nan must be a"),
    "rtol too small": ({"run": "t1 = 1.0\nrtol = 1e-30"}, "use rtol >= 2.2e-14."),
    "unknown section": ({"bogus": ""}, "unknown section [bogus]"),
    "a turning polar surface": (
        {"surface": "a = 1\nomega = 1.0"},
        "surface.omega does not apply to [surface] kind = 'power'",
    ),
    "a rate that is not a number": (
        {"surface": 'kind = "paraboloid"\nomega = "fast"', "initial": "x = 0.1"},
        "surface.omega = 'fast' must be a finite number",
    ),
    "an angle without a turning surface": (
        {"surface": 'kind = "paraboloid"', "initial": "x = 0.1\nsurface_angle = 0.5"},
        "(a surface angle needs [surface] omega)",
    ),
    "off the domain": ({"surface": "a = 1\nh = 2\nn = 0.5"}, "outside the surface's domain"),
    "not TOML": (None, "not valid TOML"),
}


@pytest.mark.parametrize("kind", BAD_CONFIGS)
def test_config_errors_exit_2_with_one_line(tmp_path, capsys, kind):
    sections, message = BAD_CONFIGS[kind]
    path = tmp_path / "bad.toml"
    if sections is None:
        path.write_text("[surface\n")
    else:
        tables = BASE_CONFIG | sections
        (tmp_path / "ragged.csv").write_text("0,0,0\n1,0,0\n0,1,0\n")
        path.write_text("".join(f"[{name}]\n{body}\n" for name, body in tables.items()))
    assert cli.main(["simulate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(path) in err and message in err, err
    assert "enable float64" not in err


def test_simulate_a_ball_on_a_paraboloid_and_on_a_height_map(tmp_path, capsys):
    x, y = np.linspace(-2, 2, 21), np.linspace(-2, 2, 25)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    np.savez(tmp_path / "map.npz", x=x, y=y, z=(xx**2 + 0.5 * yy**2) / 2)
    ball = "[sphere]\nradius = 0.1\n[initial]\nx = 0.5\nydot = 0.3\n[run]\nt1 = 5.0\n"
    surfaces = {
        "paraboloid": 'kind = "paraboloid"\na = 1.0\nb = 0.5',
        "grid": 'kind = "grid"\nfile = "map.npz"',
    }
    reports = {}
    for name, surface in surfaces.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(f"[surface]\n{surface}\n{ball}")
        assert cli.main(["simulate", str(path), "--json", "--num-points", "101"]) == 0
        reports[name] = _json(capsys)
        assert reports[name]["status"].startswith("SUCCESS")
        assert reports[name]["energy_drift_relative"] < 1e-8
    # The height map samples the same paraboloid, which its spline (degree 7) reproduces: they
    # agree to the solves' accuracy.
    assert abs(reports["grid"]["rho_max"] - reports["paraboloid"]["rho_max"]) < 1e-7


def test_simulate_a_marble_with_spin(tmp_path, capsys):
    path = tmp_path / "marble.toml"
    path.write_text(
        '[surface]\nkind = "paraboloid"\na = 1.0\nb = -0.3\n[sphere]\nrolling = "marble"\n'
        "[initial]\nx = 0.8\nydot = 0.8\nspin = 0.1\n[run]\nt1 = 3.0\n"
    )
    out = tmp_path / "marble.csv"
    assert cli.main(["simulate", str(path), "--json", "--out", str(out)]) == 0
    report = _json(capsys)
    assert report["status"].startswith("SUCCESS") and report["energy_drift_relative"] < 1e-8
    table = pandas.read_csv(out, comment="#")
    assert "spin" in table.columns and abs(table["spin"].iloc[0] - 0.1) < 1e-12
    assert abs(table["spin"].iloc[-1] - 0.1) > 1e-3  # driven by the saddle


def test_warnings_are_one_line(tmp_path, capsys):
    path = tmp_path / "k.toml"
    path.write_text("[surface]\na = 1\n[sphere]\nk = 5\n[initial]\nrho = 1\nphidot = 3\n")
    with path.open("a") as f:
        f.write("[run]\nt1 = 0.5\nnum_points = 11\n")
    assert cli.main(["simulate", str(path)]) == 0
    err = capsys.readouterr().err.strip()
    assert (
        err
        == "spherejax: warning: k=5.0 lies outside the physical range 0 <= k <= 2/3 of a "
        + ("sphere's inertia.")
    )


def test_missing_config_and_unknown_case(capsys, tmp_path):
    assert cli.main(["simulate", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli.main(["simulate", "--case", "9"]) == 2
    assert "special case must be one of" in capsys.readouterr().err


def test_the_command_makes_every_core_a_device():
    code = "from spherejax import runtime; runtime.use_every_core(); import jax, os; "
    code += "print(jax.device_count(), len(os.sched_getaffinity(0)))"
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    devices, cores = out.stdout.split()
    assert devices == cores

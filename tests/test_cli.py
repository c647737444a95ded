"""The `spherejax` command: each subcommand, each sample config, each class of config error."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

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
    assert cli.main(argv) == 0
    summary = _json(capsys)
    assert summary["status"].startswith("LIFTOFF at t = 0.35076")
    samples = np.loadtxt(tmp_path / "run.csv", delimiter=",")
    assert samples.shape == (101, 5) and np.isnan(samples[-1, 1])
    assert (tmp_path / "run.png").stat().st_size > 10_000
    assert (tmp_path / "run.gif").read_bytes()[:3] == b"GIF"


def test_simulate_the_sample_config(examples, capsys, tmp_path):
    out = tmp_path / "case6.npz"
    assert cli.main(["simulate", str(examples / "case6.toml"), "--json", "--out", str(out)]) == 0
    assert _json(capsys)["status"].startswith("SINGULAR at t = 13.4997")
    assert int(np.load(out)["status"]) == 3


def test_sweep_sample_config_resumes_from_its_store(examples, capsys):
    config = str(examples / "separatrix_sweep.toml")
    assert cli.main(["sweep", config, "--no-progress"]) == 0
    first = _json(capsys)
    assert first["rows"] == 96 and (examples / "separatrix.zarr" / "zarr.json").exists()
    assert cli.main(["sweep", config, "--no-progress"]) == 0
    assert _json(capsys) == first


@pytest.mark.parametrize("name", ["kepler_fit.toml", "trajectory_fit.toml"])
def test_fit_sample_configs(examples, capsys, name, tmp_path):
    plot = tmp_path / "fit.png"
    assert cli.main(["fit", str(examples / name), "--no-progress", "--plot", str(plot)]) == 0
    report = _json(capsys)
    assert report["converged"] and plot.stat().st_size > 10_000
    if name == "kepler_fit.toml":
        assert abs(report["values"]["surface.a"] + 1) < 1e-3
    else:
        assert abs(report["values"]["surface.a"] - 1) < 4 * report["stderr"]["surface.a"]


BAD_CONFIGS = {
    "unknown key": ("[surface]\na = 1\nq = 2\n", "unknown key surface.q; allowed: a, h, n"),
    "wrong type": ('[surface]\na = "x"\n', "surface.a = 'x' must be a number"),
    "invalid value": ("[surface]\na = 1\n[sphere]\nm = -1\n", "sphere.m = -1 must be a number > 0"),
    "unknown section": ("[surface]\na = 1\n[bogus]\n", "unknown section [bogus]"),
    "off the domain": ("[surface]\na = 1\nh = 2\nn = 0.5\n", "outside the surface's domain"),
    "not TOML": ("[surface\n", "not valid TOML"),
}


@pytest.mark.parametrize("kind", BAD_CONFIGS)
def test_config_errors_exit_2_with_one_line(tmp_path, capsys, kind):
    text, message = BAD_CONFIGS[kind]
    path = tmp_path / "bad.toml"
    path.write_text(
        text + ("[initial]\nrho = 1.0\nphidot = 1.0\n[run]\nt1 = 1.0\n" * (kind != "not TOML"))
    )
    assert cli.main(["simulate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(path) in err and message in err, err


def test_missing_config_and_unknown_case(capsys, tmp_path):
    assert cli.main(["simulate", str(tmp_path / "none.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert cli.main(["simulate", "--case", "9"]) == 2
    assert "special case must be one of" in capsys.readouterr().err


def test_the_command_makes_every_core_a_device():
    code = "from spherejax import cli; cli.use_every_core(); import jax, os; "
    code += "print(jax.device_count(), len(os.sched_getaffinity(0)))"
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    devices, cores = out.stdout.split()
    assert devices == cores

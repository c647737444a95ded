"""The `spherejax` command."""

import json
import os
import subprocess
import sys

from spherejax import cli


def test_demo_writes_figures_and_a_summary(tmp_path, capsys):
    assert cli.main(["demo", "--out", str(tmp_path), "--t1", "20", "--num-points", "201"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"].startswith("SUCCESS")
    assert summary["energy_drift_relative"] < 1e-8
    assert summary["angular_momentum_drift_relative"] < 1e-8
    for name in ("case1_orbit_xy.png", "case1_trajectory_3d.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_the_command_makes_every_core_a_device():
    code = "from spherejax import cli; cli.use_every_core(); import jax, os; "
    code += "print(jax.device_count(), len(os.sched_getaffinity(0)))"
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    devices, cores = out.stdout.split()
    assert devices == cores

"""The `spherejax` command."""

import json

from spherejax import cli


def test_demo_writes_figures_and_a_summary(tmp_path, capsys):
    assert cli.main(["demo", "--out", str(tmp_path), "--t1", "20", "--num-points", "201"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["status"].startswith("SUCCESS")
    assert summary["energy_drift_relative"] < 1e-8
    assert summary["angular_momentum_drift_relative"] < 1e-8
    for name in ("case1_orbit_xy.png", "case1_trajectory_3d.png"):
        assert (tmp_path / name).stat().st_size > 10_000

"""Every fenced python block of the README runs as written, in order, in a fresh interpreter."""

import os
import pathlib
import re
import subprocess
import sys

README = pathlib.Path(__file__).parent.parent / "README.md"


def python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)


def test_the_readme_shows_python():
    assert len(python_blocks()) >= 5


def test_readme_python_blocks_run_in_order(tmp_path):
    (tmp_path / "readme.py").write_text("\n".join(python_blocks()))
    env = dict(os.environ, MPLBACKEND="Agg")
    run = subprocess.run(
        [sys.executable, "readme.py"], cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=900,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-4000:]
    out = run.stdout
    # What the comments promise is what is printed.
    promises = ("SUCCESS at t = 100", "2 solves: 2 SUCCESS.", "SINGULAR at t = 13.4997")
    promises += ("SUCCESS at t = 20", "reached the edge of the surface's domain")
    promises += ("0.8439003", "0.3507654")  # the escape separatrix at infinity; case 5's lift-off
    promises += ("4.04075764", "1.0827177")  # the rotating saddle's windows, closed and Floquet
    for promise in promises:
        assert promise in out, out
    assert "Motion.FALLS" in out and "'falls in'" in out and "rho0" in out, out
    assert (tmp_path / "case6.png").stat().st_size > 10_000
    assert (tmp_path / "roll.gif").stat().st_size < 2_000_000

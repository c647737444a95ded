"""Cold and warm runs of the command: the persistent compilation cache's effect.

Runs `spherejax simulate --case 6 --json` and `spherejax fit examples/kepler_fit.toml` REPEATS + 1
times each in fresh processes sharing a new, empty cache directory (one per command): the first
run compiles and keeps its traces (cold), the others load them (warm). Prints JSON with the
process wall times, the solve's own time (`wall_time_s`, compile included, for simulate) and the
ratio of cold to warm medians; the goal is a ratio of at least 2.
"""

import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

REPEATS = 3
EXAMPLES = pathlib.Path(__file__).resolve().parent.parent / "examples"
COMMANDS = {
    "simulate": ["simulate", "--case", "6", "--json"],
    "fit": ["fit", str(EXAMPLES / "kepler_fit.toml"), "--no-progress"],
}


def run(command, env) -> tuple[float, dict]:
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "spherejax.cli", *command], env=env, capture_output=True,
        text=True, check=True,
    )  # fmt: skip
    return time.perf_counter() - start, json.loads(out.stdout.strip().splitlines()[-1])


def cold_and_warm(command) -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, JAX_COMPILATION_CACHE_DIR=cache)
        cold_wall, cold = run(command, env)
        warm = [run(command, env) for _ in range(REPEATS)]
        entries = len(os.listdir(cache))
    warm_wall = statistics.median(w for w, _ in warm)
    report = {
        "command": "spherejax " + " ".join(command),
        "cache_entries": entries,
        "cold": {"process_s": cold_wall},
        "warm_median": {"process_s": warm_wall},
        "ratio_process": cold_wall / warm_wall,
    }
    if "wall_time_s" in cold:
        warm_solve = statistics.median(r["wall_time_s"] for _, r in warm)
        report["cold"]["solve_s"] = cold["wall_time_s"]
        report["warm_median"]["solve_s"] = warm_solve
        report["ratio_solve"] = cold["wall_time_s"] / warm_solve
    results = [cold] + [r for _, r in warm]
    same = {json.dumps({k: v for k, v in r.items() if k != "wall_time_s"}) for r in results}
    report["same_result"] = len(same) == 1
    report["steps"] = cold.get("num_steps", cold.get("steps"))
    return report


def main() -> None:
    reports = {name: cold_and_warm(command) for name, command in COMMANDS.items()}
    print(json.dumps({**reports, "goal_ratio": 2.0}))


if __name__ == "__main__":
    main()

"""Cold and warm runs of the command: the persistent compilation cache's effect.

Runs `spherejax simulate --case 6 --json` REPEATS + 1 times in fresh processes sharing a new,
empty cache directory: the first run compiles (cold), the others load from the cache (warm).
Prints JSON with the process wall times, the solve's own time (`wall_time_s`, compile included)
and the ratio of cold to warm medians; the goal is a ratio of at least 2.
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

REPEATS = 3
COMMAND = ["simulate", "--case", "6", "--json"]


def run(env) -> tuple[float, dict]:
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "spherejax.cli", *COMMAND], env=env, capture_output=True,
        text=True, check=True,
    )  # fmt: skip
    return time.perf_counter() - start, json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, JAX_COMPILATION_CACHE_DIR=cache)
        cold_wall, cold = run(env)
        warm = [run(env) for _ in range(REPEATS)]
        entries = len(os.listdir(cache))
    warm_wall = statistics.median(w for w, _ in warm)
    warm_solve = statistics.median(r["wall_time_s"] for _, r in warm)
    statuses = {cold["status"][:40]} | {r["status"][:40] for _, r in warm}
    print(
        json.dumps(
            {
                "command": "spherejax " + " ".join(COMMAND),
                "cache_entries": entries,
                "cold": {"process_s": cold_wall, "solve_s": cold["wall_time_s"]},
                "warm_median": {"process_s": warm_wall, "solve_s": warm_solve},
                "ratio_process": cold_wall / warm_wall,
                "ratio_solve": cold["wall_time_s"] / warm_solve,
                "num_steps": cold["num_steps"],
                "same_result": len(statuses) == 1,
                "goal_ratio": 2.0,
            }
        )
    )


if __name__ == "__main__":
    main()

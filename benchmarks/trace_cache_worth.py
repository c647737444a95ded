"""What the kept traces are worth: warm runs of the command with and without them.

Runs `spherejax simulate --case 6 --json` in fresh processes, with two new, empty cache folders:
one with spherejax's kept traces and JAX's compilation cache, one with JAX's cache alone (the
command with `trace_cache.use_directory` made to keep nothing). Each folder is warmed by one
(cold) run, then the two are run REPEATS times each, alternately. Prints JSON with the process
wall times, their medians and the saving of the traces, 1 - on / off; they stay if it is at
least 0.3.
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
ON = "import sys\nfrom spherejax.cli import main\nsys.exit(main())"
OFF = (
    "import sys\nfrom spherejax._caching import trace_cache\n"
    "trace_cache.use_directory = lambda path: None\n" + ON
)


def run(code: str, env: dict) -> tuple[float, dict]:
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", code, *COMMAND], env=env, capture_output=True, text=True, check=True
    )
    return time.perf_counter() - start, json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    with tempfile.TemporaryDirectory() as on, tempfile.TemporaryDirectory() as off:
        kinds = {
            "traces_on": (ON, dict(os.environ, JAX_COMPILATION_CACHE_DIR=on)),
            "traces_off": (OFF, dict(os.environ, JAX_COMPILATION_CACHE_DIR=off)),
        }
        cold = {kind: run(*args)[0] for kind, args in kinds.items()}
        warm = {kind: [] for kind in kinds}
        results = []
        for _ in range(REPEATS):
            for kind, args in kinds.items():
                wall, result = run(*args)
                warm[kind].append(wall)
                results.append({k: v for k, v in result.items() if k != "wall_time_s"})
    report = {
        kind: {
            "cold_process_s": round(cold[kind], 2),
            "warm_process_s": [round(w, 2) for w in warm[kind]],
            "warm_median_s": round(statistics.median(warm[kind]), 2),
        }
        for kind in kinds
    }
    report["same_result"] = len({json.dumps(r, sort_keys=True) for r in results}) == 1
    saving = 1 - report["traces_on"]["warm_median_s"] / report["traces_off"]["warm_median_s"]
    print(json.dumps(report | {"saving": round(saving, 3), "goal_saving": 0.3}))


if __name__ == "__main__":
    main()

"""The sweep on whatever `jax.devices()` holds: rows/s, steps/s, lanes busy and peak memory.

Two workloads, in float64 at rtol 1e-10, atol 1e-12, sharded over every device of the process:
- the uniform sweep of `sweep_throughput.py`: starts within 5% of special case 1, to t = 100
  (every row takes about the same steps);
- the phase map of `phase_map.py`: special case 6, rho0 x phidot0 on a near-square grid, to
  t = 60 (rows of 15 to 433 steps, which fall, escape, lift off or stay bound).
Each runs at 10^5 and 10^6 rows on an accelerator and at 10^4 on a CPU (`--sizes` to choose),
into a zarr store read lazily, as a large sweep is. A first sweep of one chunk compiles; the
sweep is then timed (`--repeats`, median). "Lanes busy" is the share of the devices' lane-steps
that advance a row: each chunk's rounds are replayed from its rows' step counts (each device
gives `LANES` lanes to its rows in turn, `round_steps` steps a round, and waits at the chunk's
end for the slowest device). Peak memory is the host's resident set and, where the device
reports it (GPUs do), the device's peak bytes in use. Prints JSON.

    python benchmarks/device.py [--sizes 10000] [--chunk 1024] [--repeats 1]
"""

import argparse
import itertools
import json
import math
import os
import platform
import resource
import statistics
import tempfile
import time

from phase_map import map_rows
from sweep_throughput import initial_conditions

from spherejax import runtime


def device_rounds(steps, lanes: int, steps_per_round: int) -> int:
    """The rounds one device's loop takes for rows of `steps` steps, in order, `lanes` at a time
    (a finished row's lane takes the next row at the next round)."""
    remaining = list(steps[:lanes])
    queue, rounds = iter(steps[lanes:]), 0
    while remaining:
        rounds += 1
        remaining = [r - steps_per_round for r in remaining]
        kept = [r for r in remaining if r > 0]
        remaining = kept + list(itertools.islice(queue, len(remaining) - len(kept)))
    return rounds


def lanes_busy(steps, chunk: int, devices: int) -> float:
    """The share of lane-steps that advance a row, over the sweep's chunks."""
    from spherejax import sweep
    from spherejax._solve.lanes import round_steps
    from spherejax._sweep.chunks import LANES, padded_rows

    per_round = round_steps(sweep.__kwdefaults__["max_steps"])
    padded = padded_rows(len(steps), chunk, devices)
    share = padded // devices
    lanes = min(LANES, share)
    busy = capacity = 0
    for start in range(0, len(steps), chunk):
        rows = list(steps[start : start + chunk])
        rows += [rows[0]] * (padded - len(rows))  # the padding solves copies of the first row
        rounds = [
            device_rounds([max(s, 1) for s in rows[d * share : (d + 1) * share]], lanes, per_round)
            for d in range(devices)
        ]
        busy += sum(rows)
        capacity += max(rounds) * lanes * per_round * devices
    return busy / capacity


def peak_device_bytes(jax) -> int | None:
    stats = [device.memory_stats() for device in jax.devices()]
    peaks = [s.get("peak_bytes_in_use") for s in stats if s]
    return max(peaks) if peaks and None not in peaks else None


def run(name: str, model, y0s, t1: float, chunk: int, repeats: int) -> dict:
    """Compile on one chunk, then time the sweep of every row into a store."""
    import jax
    import numpy as np

    import spherejax as sj

    options = dict(chunk_size=chunk, resume=False, progress=False, lazy=True)
    with tempfile.TemporaryDirectory() as tmp:
        store = os.path.join(tmp, "sweep.zarr")
        sj.sweep(model, y0s[: min(chunk, len(y0s))], t1, store=store, **options)
        times, result = [], None
        for _ in range(repeats):
            begin = time.perf_counter()
            result = sj.sweep(model, y0s, t1, store=store, **options)
            times.append(time.perf_counter() - begin)
        steps, counts = np.asarray(result.num_steps), result.counts()
    seconds = statistics.median(times)
    return {
        "workload": name,
        "rows": len(y0s),
        "seconds": seconds,
        "rows_per_s": len(y0s) / seconds,
        "steps_per_s": float(steps.sum()) / seconds,
        "steps_per_row": {
            "min": int(steps.min()),
            "mean": float(steps.mean()),
            "max": int(steps.max()),
        },
        "lanes_busy": lanes_busy(steps, chunk, jax.device_count()),
        "statuses": counts,
        "peak_host_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_device_bytes": peak_device_bytes(jax),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", default=None, help="rows, comma-separated")
    parser.add_argument("--chunk", type=int, default=1024)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    runtime.use_every_core()
    import jax

    jax.config.update("jax_enable_x64", True)
    accelerator = jax.devices()[0].platform != "cpu"
    default = "100000,1000000" if accelerator else "10000"
    sizes = [int(s) for s in (args.sizes or default).split(",") if s]
    results = []
    for size in sizes:
        model, y0s = initial_conditions(size)
        results.append(run("uniform", model, y0s, 100.0, args.chunk, args.repeats))
        side = math.isqrt(size)
        model, y0s = map_rows(side, size // side)
        results.append(run("phase_map", model, y0s, 60.0, args.chunk, args.repeats))
    print(json.dumps({
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                    "devices": [d.device_kind for d in jax.devices()], "jax": jax.__version__},
        "setup": {"dtype": "float64", "rtol": 1e-10, "atol": 1e-12, "chunk": args.chunk,
                  "repeats": args.repeats},
        "results": results,
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()

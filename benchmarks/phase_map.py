"""A heterogeneous phase map: `sj.sweep` against a same-stops scipy loop and a sorted oracle.

Special case 6's surface z = -0.1 (rho - 0.08)^(-1/3) (k = 1/2, g = 1), rho0 in [0.3, 2] x
phidot0 in [0.05, 1.2] (32 x 64 rows, rhodot0 = 0), to t = 60 at rtol 1e-10, atol 1e-12. Its rows
are bound, fall in (SINGULAR), escape or lift off, and take from tens to hundreds of steps, so a
vmapped while loop leaves most lanes idle; `sj.sweep` refills them (`spherejax/_solve/lanes.py`).
In one run it measures:
- the sweep (compiled first, median of repeats) on every device of this process;
- a scipy `solve_ivp` DOP853 loop on a random sample of the rows with the same stops (lift-off
  where g + f' rho phidot^2 + f'' rhodot^2 = 0, the slope reaching 1e4), closed form in floats;
- the oracle: the same rows sorted by their true step count and solved as plain vmapped batches
  of `--oracle-batch` rows (`sj.simulate`, sharded over the devices), the best a sweep without
  refilling could do;
- the same sweep on one device (a child process: the device count is fixed at start-up).
Prints JSON.

    python benchmarks/phase_map.py [--rho 32] [--phidot 64] [--repeats 3]
"""

import argparse
import json
import os
import subprocess
import sys
import time

from timing import median_time

from spherejax import runtime


def scipy_loop(surface, k: float, g: float, y0s, t1: float, rtol: float, atol: float):
    """Per-row seconds and final statuses of DOP853 with the sweep's stops (plain floats)."""
    import numpy as np
    from scipy.integrate import solve_ivp

    a, h, n = (float(v) for v in (surface.a, surface.h, surface.n))

    def rhs(t, y):
        rho, rhodot, _, phidot = y
        x = rho - h
        slope = a * n * x ** (n - 1)
        curvature = a * n * (n - 1) * x ** (n - 2)
        rhoddot = (-slope * curvature * rhodot**2 + rho * phidot**2 - g * slope / (1 + k)) / (
            1 + slope * slope
        )
        return [rhodot, rhoddot, phidot, -2 * rhodot * phidot / rho]

    def lifts_off(t, y):
        rho, rhodot, _, phidot = y
        x = rho - h
        return (
            g + a * n * x ** (n - 1) * rho * phidot**2 + a * n * (n - 1) * x ** (n - 2) * rhodot**2
        )

    def too_steep(t, y):
        return 1e4 - abs(a * n * (y[0] - h) ** (n - 1))

    for event in (lifts_off, too_steep):
        event.terminal, event.direction = True, -1
    statuses, start = [], time.perf_counter()
    for y0 in y0s:
        sol = solve_ivp(rhs, (0.0, t1), y0, method="DOP853", rtol=rtol, atol=atol,
                        events=(lifts_off, too_steep))  # fmt: skip
        statuses.append(0 if sol.status == 0 else (1 if sol.t_events[0].size else 3))
    return (time.perf_counter() - start) / len(y0s), np.array(statuses)


def map_rows(rho: int, phidot: int):
    """Special case 6's model and its map's starts: `rho` x `phidot` rows, rhodot0 = 0."""
    import numpy as np

    import spherejax as sj

    axes = {"rho": np.linspace(0.3, 2.0, rho), "phidot": np.linspace(0.05, 1.2, phidot)}
    return sj.cases.special_case(6).model, sj.sweep_grid([0.3, 0.0, 0.0, 0.05], axes)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rho", type=int, default=32)
    parser.add_argument("--phidot", type=int, default=64)
    parser.add_argument("--t1", type=float, default=60.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scipy-sample", type=int, default=200)
    parser.add_argument("--oracle-batch", type=int, default=256)
    parser.add_argument("--devices", type=int, default=None, help="host devices (default: cores)")
    parser.add_argument("--child", action="store_true", help="time the sweep only")
    args = parser.parse_args()
    if args.devices:
        os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={args.devices}"
    runtime.use_every_core()
    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    import spherejax as sj
    from spherejax._solve import lanes as _lanes
    from spherejax._sweep import chunks as _chunks

    rtol, atol = 1e-10, 1e-12
    model, y0s = map_rows(args.rho, args.phidot)
    results = []

    def run_sweep():
        results.append(sj.sweep(model, y0s, args.t1, rtol=rtol, atol=atol, progress=False))

    sweep_s = median_time(run_sweep, args.repeats)
    if args.child:
        print(json.dumps({"devices": jax.device_count(), "sweep_s": sweep_s}))
        return
    child = [
        sys.executable,
        __file__,
        "--child",
        "--devices",
        "1",
        "--rho",
        str(args.rho),
        "--phidot",
        str(args.phidot),
        "--t1",
        str(args.t1),
        "--repeats",
        str(args.repeats),
    ]
    one_device = json.loads(
        subprocess.run(child, capture_output=True, text=True, check=True).stdout
    )
    result = results[-1]
    steps = result.num_steps

    mesh = Mesh(np.array(jax.devices()), ("batch",))
    sharding = NamedSharding(mesh, PartitionSpec("batch"))
    order = np.argsort(steps, kind="stable")
    batch = args.oracle_batch
    batches = [order[i : i + batch] for i in range(0, order.size, batch)]

    def run_oracle():
        for rows in batches:
            padded = np.resize(rows, batch)  # one compiled shape
            ys = jax.device_put(y0s[padded], sharding)
            traj = sj.simulate(model, ys, args.t1, num_points=201, rtol=rtol, atol=atol)
            jax.block_until_ready(traj.y_end)

    oracle_s = median_time(run_oracle, args.repeats)

    rng = np.random.default_rng(0)
    sample = rng.choice(len(y0s), min(args.scipy_sample, len(y0s)), replace=False)
    scipy_per_row, scipy_status = scipy_loop(
        model.surface, float(model.k), float(model.g), y0s[sample], args.t1, rtol, atol
    )
    print(json.dumps({
        "devices": jax.device_count(),
        "rows": len(y0s),
        "statuses": result.counts(),
        "steps": {"min": int(steps.min()), "mean": float(steps.mean()), "max": int(steps.max())},
        "sweep_s": sweep_s,
        "sweep_per_row_ms": 1e3 * sweep_s / len(y0s),
        "scipy_per_row_ms": 1e3 * scipy_per_row,
        "speedup_vs_scipy": scipy_per_row * len(y0s) / sweep_s,
        "scipy_status_agreement": float(np.mean(scipy_status == np.asarray(result.status)[sample])),
        "one_device_s": one_device["sweep_s"],
        "devices_speedup": one_device["sweep_s"] / sweep_s,
        "oracle_s": oracle_s,
        "sweep_over_oracle": sweep_s / oracle_s,
        "lanes_per_device": min(_chunks.LANES, len(y0s) // jax.device_count()),
        "round_steps": _lanes.round_steps(sj.sweep.__kwdefaults__["max_steps"]),
    }, indent=1))  # fmt: skip


if __name__ == "__main__":
    main()

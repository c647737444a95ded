"""Sweep throughput against scipy, against the bare right-hand-side bound, and its scaling.

4000 initial conditions near special case 1 to t = 100 at rtol 1e-10, atol 1e-12, solved by
`sj.sweep` sharded over every device (one XLA host device per core on a CPU, all GPUs on a GPU
machine). In one run it measures:
- throughput against a scipy `solve_ivp` DOP853 loop at the same tolerances, timed on a random
  100 of the initial conditions and scaled per trajectory, with the closed form (eqs. 21-22) in
  plain floats (the fastest right-hand side scipy can call) and, on 25 of them, as NumPy code;
- the same sweep on one device (a child process, since the device count is fixed at start-up);
- the bare bound: the library's vector field evaluated steps x stages times (13 new stages a
  Dopri8 step), as one vectorised loop over the batch on the same devices;
- accuracy: final states of a few trajectories against scipy DOP853 at rtol 1e-13;
- scaling from 1e2 to 1e6 trajectories with a zarr store, each size in a fresh process
  (time and peak resident memory), to a shorter t1 so the largest size stays minutes long.
Prints JSON.

    python benchmarks/sweep_throughput.py [--n 4000] [--repeats 3] [--sizes 100,1000,...]
"""

import argparse
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

from timing import median_time

from spherejax import runtime

DOPRI8_NEW_STAGES = 13  # 14 stages, first same as last


def initial_conditions(n: int, seed: int = 0):
    import numpy as np

    import spherejax as sj

    case = sj.cases.special_case(1)
    rng = np.random.default_rng(seed)
    return case.model, np.asarray(case.y0) * (1 + 0.05 * rng.uniform(-1, 1, (n, 4)))


def time_sweep(n: int, t1: float, repeats: int, store: str | None = None) -> dict:
    """Median wall time of sj.sweep on this process's devices (with a store, its result is
    read lazily, as a sweep of millions of rows would be)."""
    import jax
    import numpy as np

    import spherejax as sj

    model, y0s = initial_conditions(n)
    results = []

    def run():
        results.append(
            sj.sweep(model, y0s, t1, store=store, resume=False, progress=False, lazy=bool(store))
        )

    seconds = median_time(run, repeats)
    result = results[-1]
    steps = np.asarray(result.num_steps)
    return {
        "devices": jax.device_count(),
        "seconds": seconds,
        "per_trajectory_s": seconds / n,
        "statuses": result.counts(),
        "mean_steps": float(steps.mean()),
        "max_steps": int(steps.max()),
        "result": result,
    }


def _closed_form_rhs(a, h, n, k, g):
    """Eqs. (21)-(22) in plain floats: the fastest right-hand side scipy can call."""

    def rhs(t, y):
        rho, rhodot, _, phidot = y
        x = rho - h
        slope = a * n * x ** (n - 1)
        metric = 1 + slope * slope
        slope_curv = a * a * n * n * (n - 1) * x ** (2 * n - 3)
        rhoddot = (-slope_curv * rhodot**2 + rho * phidot**2 - g * slope / (1 + k)) / metric
        return [rhodot, rhoddot, phidot, -2 * rhodot * phidot / rho]

    return rhs


def _numpy_rhs(a, h, n, k, g):
    """The same equations as NumPy array code (tests/helpers.py), as a typical user writes it."""
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    from helpers import closed_form_vector_field

    return lambda t, y: closed_form_vector_field(y, a, h, n, k, g)


def time_scipy(model, y0s, t1, rtol, atol, make_rhs=_closed_form_rhs) -> tuple[float, list]:
    import numpy as np
    from scipy.integrate import solve_ivp

    s = model.surface
    rhs = make_rhs(*(float(v) for v in (s.a, s.h, s.n, model.k, model.g)))
    finals, start = [], time.perf_counter()
    for y0 in y0s:
        sol = solve_ivp(rhs, (0.0, t1), y0, method="DOP853", rtol=rtol, atol=atol)
        finals.append(sol.y[:, -1])
    return (time.perf_counter() - start) / len(y0s), np.array(finals)


def time_bare_bound(model, y0s, evaluations: int, repeats: int) -> float:
    """The vector field evaluated `evaluations` times, vectorised over the sharded batch."""
    import equinox as eqx
    import jax
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.devices()), ("batch",))
    ys = jax.device_put(y0s, NamedSharding(mesh, PartitionSpec("batch")))

    @eqx.filter_jit
    def loop(model, ys):
        field = jax.vmap(lambda y: model.vector_field(0.0, y))
        # A tiny Euler update keeps each evaluation dependent on the last (nothing hoisted).
        return jax.lax.fori_loop(0, evaluations, lambda i, y: y + 1e-9 * field(y), ys)

    return median_time(lambda: jax.block_until_ready(loop(model, ys)), repeats)


def scaling_point(size: int, t1: float) -> dict:
    """Run in a fresh process: sweep `size` trajectories into a store, report time and memory."""
    with tempfile.TemporaryDirectory() as tmp:
        timing = time_sweep(size, t1, repeats=1, store=os.path.join(tmp, "sweep.zarr"))
    timing.pop("result")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # kB on Linux
    return dict(timing, size=size, peak_rss_mb=peak)


def _child(*args: str) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, *args], capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=4000)
    parser.add_argument("--t1", type=float, default=100.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scipy-sample", type=int, default=100)
    parser.add_argument("--accuracy-sample", type=int, default=5)
    parser.add_argument("--sizes", default="100,1000,10000,100000,1000000")
    parser.add_argument("--scaling-t1", type=float, default=10.0)
    parser.add_argument("--devices", type=int, default=None, help="host devices (default: cores)")
    parser.add_argument("--child", choices=("sweep", "scaling"), default=None)
    args = parser.parse_args()
    if args.devices:
        os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={args.devices}"
    runtime.use_every_core()
    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np

    if args.child == "sweep":
        timing = time_sweep(args.n, args.t1, args.repeats)
        timing.pop("result")
        print(json.dumps(timing))
        return
    if args.child == "scaling":
        print(json.dumps(scaling_point(args.n, args.scaling_t1)))
        return

    rtol, atol = 1e-10, 1e-12
    model, y0s = initial_conditions(args.n)
    sweep = time_sweep(args.n, args.t1, args.repeats)
    result = sweep.pop("result")
    one_device = _child("--child", "sweep", "--devices", "1", "--n", str(args.n),
                        "--t1", str(args.t1), "--repeats", str(args.repeats))  # fmt: skip

    rng = np.random.default_rng(1)
    sample = rng.choice(args.n, args.scipy_sample, replace=False)
    scipy_per_traj, _ = time_scipy(model, y0s[sample], args.t1, rtol, atol)
    numpy_sample = sample[: max(1, args.scipy_sample // 4)]
    scipy_numpy_per_traj, _ = time_scipy(model, y0s[numpy_sample], args.t1, rtol, atol, _numpy_rhs)

    check = sample[: args.accuracy_sample]
    _, reference = time_scipy(model, y0s[check], args.t1, 1e-13, 1e-15)
    scales = np.stack([np.asarray(model.natural_scales(y)) for y in y0s[check]])
    accuracy = float(np.max(np.abs(result.final[check] - reference) / scales))

    evaluations = round(sweep["mean_steps"] * DOPRI8_NEW_STAGES)
    bare = time_bare_bound(model, y0s, evaluations, args.repeats)

    scaling = [
        _child("--child", "scaling", "--n", str(size), "--scaling-t1", str(args.scaling_t1))
        for size in (int(s) for s in args.sizes.split(",") if s)
    ]
    for point in scaling:
        point["per_trajectory_us"] = 1e6 * point.pop("per_trajectory_s")

    print(json.dumps({
        "machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                    "device": jax.devices()[0].device_kind, "jax": jax.__version__},
        "setup": {"n": args.n, "t1": args.t1, "rtol": rtol, "atol": atol,
                  "repeats": args.repeats, "scipy_sample": args.scipy_sample},
        "sweep": sweep,
        "sweep_one_device": one_device,
        "scipy_dop853_per_trajectory_s": scipy_per_traj,
        "speedup_over_scipy": scipy_per_traj / sweep["per_trajectory_s"],
        "speedup_over_scipy_one_device": scipy_per_traj / one_device["per_trajectory_s"],
        "scipy_numpy_rhs_per_trajectory_s": scipy_numpy_per_traj,
        "speedup_over_scipy_numpy_rhs": scipy_numpy_per_traj / sweep["per_trajectory_s"],
        "sharding_speedup": one_device["seconds"] / sweep["seconds"],
        "max_scaled_error_vs_scipy_1e-13": accuracy,
        "bare_bound": {"evaluations": evaluations, "seconds": bare,
                       "ratio_sweep_over_bare": sweep["seconds"] / bare},
        "scaling": {"t1": args.scaling_t1, "points": scaling,
                    "time_per_trajectory_spread": max(p["per_trajectory_us"] for p in scaling[1:])
                    / min(p["per_trajectory_us"] for p in scaling[1:]) if len(scaling) > 2
                    else math.nan},
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()

"""What locating every stop at its true time costs, and what the earlier event wiring missed.

Three ways to watch the same stop conditions (lift-off, steepness, axis, domain edge) in the
same Dopri8 solve on the same dimensionless state, in one run:

- "newton": one diffrax event condition per stop, located by Newton's method from the end of
  the step (the wiring `sj.simulate` used before);
- "bisection": the conditions folded into their minimum, located by bisection on the step's
  bracket, but tested at step ends only;
- "guarded": the same, with `GuardedSolver` following each condition inside every step (what
  `sj.simulate` does now).

Two problems: 4000 initial conditions near special case 1 to t = 100 (nothing stops: the
guard's cost per step), and 1000 random starts on the gravity well z = -1/rho (k = 0.4) of
which about half lift off (what each wiring reports). Times are medians after compiling; the
machine is noisy, so read the ratios. This measures internal choices, so it imports
`spherejax._watch` and `spherejax._events`. Prints JSON.

    python benchmarks/event_location.py [--n 4000] [--repeats 3]
"""

import argparse
import json
import platform
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optimistix as optx  # noqa: E402

import spherejax as sj  # noqa: E402
from spherejax._models.stops import all_stops  # noqa: E402
from spherejax._solve.watch import GuardedSolver, StopWatch  # noqa: E402

RTOL, ATOL = 1e-10, 1e-12


def make_solve(model, t1, wiring):
    """A compiled vmapped solve of `model` watched by `wiring`; returns (status, t_end, steps)."""
    stops = all_stops(model, ())
    statuses = jnp.asarray([stop.status for stop in stops])

    @eqx.filter_jit
    def solve(model, y0s):
        def one(y0):
            scales = model.natural_scales(y0)
            watch = StopWatch(model, scales, 0.0, y0 / scales, stops)
            if wiring == "newton":
                conds = tuple(
                    (lambda t, y, args, _s=s, **kw: _s.condition(t, y * scales, model))
                    for s in stops
                )
                event = diffrax.Event(conds, root_finder=optx.Newton(rtol=RTOL, atol=ATOL))
            else:
                event = watch.event(8 * float(jnp.finfo(float).eps), t1)
            solver = (
                GuardedSolver(diffrax.Dopri8(scan_kind="lax"))
                if wiring == "guarded"
                else diffrax.Dopri8()
            )
            sol = diffrax.diffeqsolve(
                diffrax.ODETerm(lambda t, u, args: model.vector_field(t, u * scales) / scales),
                solver,
                0.0,
                t1,
                None,
                y0 / scales,
                args=watch,
                saveat=diffrax.SaveAt(t1=True),
                stepsize_controller=diffrax.PIDController(rtol=RTOL, atol=ATOL),
                max_steps=100_000,
                throw=False,
                event=event,
            )
            fired = sol.result == diffrax.RESULTS.event_occurred
            if wiring == "newton":
                index = jnp.argmax(jnp.stack(sol.event_mask))
            else:
                index = watch.which(sol.ts[0], sol.ys[0])
            status = jnp.where(fired, statuses[index], sj.Status.SUCCESS)
            status = jnp.where(
                (sol.result == diffrax.RESULTS.successful) | fired, status, sj.Status.NONFINITE
            )
            return status, sol.ts[0], sol.stats["num_steps"]

        return jax.vmap(one)(y0s)

    return lambda y0s: solve(model, y0s)


def measure(solve, y0s, repeats):
    start = time.perf_counter()
    jax.block_until_ready(solve(y0s))
    compile_s = time.perf_counter() - start
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = jax.block_until_ready(solve(y0s))
        times.append(time.perf_counter() - start)
    status, t_end, steps = (np.asarray(x) for x in out)
    counts = {
        sj.Status(int(c)).name: int(k)
        for c, k in zip(*np.unique(status, return_counts=True), strict=True)
    }
    seconds = statistics.median(times)
    return {
        "seconds": seconds,
        "per_trajectory_s": seconds / len(y0s),
        "first_call_s": compile_s,
        "mean_steps": float(steps.mean()),
        "statuses": counts,
        "t_end": t_end,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=4000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    case = sj.cases.special_case(1)
    uniform = jnp.asarray(np.asarray(case.y0) * (1 + 0.05 * rng.uniform(-1, 1, (args.n, 4))))
    well = sj.RollingSphere(sj.PowerSurface(-1.0, 0.0, -1.0), k=0.4)
    rho = rng.uniform(1.0, 3.0, 1000)
    lifting = jnp.asarray(
        np.stack(
            [
                rho,
                rng.uniform(-0.3, 0.1, rho.size),
                rng.uniform(0, 6, rho.size),
                rng.uniform(0.0, 0.42, rho.size) / rho**2,
            ],
            1,
        )  # fmt: skip
    )
    report = {
        "machine": {"platform": platform.platform(), "devices": str(jax.devices())},
        "jax": jax.__version__,
        "diffrax": diffrax.__version__,
    }
    for name, model, y0s, t1 in (
        ("special_case_1", case.model, uniform, 100.0),
        ("gravity_well_liftoff", well, lifting, 10.0),
    ):
        results = {w: measure(make_solve(model, t1, w), y0s, args.repeats) for w in WIRINGS}
        guarded = results["guarded"]
        for wiring, result in results.items():
            result["time_ratio_to_guarded"] = result["seconds"] / guarded["seconds"]
            lift = (guarded["statuses"].get("LIFTOFF", 0), result["statuses"].get("LIFTOFF", 0))
            result["liftoffs_guarded_vs_this"] = lift
            result["max_t_end_difference_to_guarded"] = float(
                np.max(np.abs(result.pop("t_end") - guarded["t_end"]))
            ) if wiring != "guarded" else 0.0  # fmt: skip
        guarded.pop("t_end", None)
        report[name] = {"n": len(y0s), "t1": t1, **results}
    print(json.dumps(report, indent=2))


WIRINGS = ("newton", "bisection", "guarded")

if __name__ == "__main__":
    main()

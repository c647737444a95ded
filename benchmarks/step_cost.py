"""Where a sweep's time per step goes under vmap: the solve built up one piece at a time.

`--n` initial conditions near special case 1 to t = 100 (rtol 1e-10, atol 1e-12), vmapped on one
device. Each line adds one piece of what `sj.sweep` does to a bare diffrax Dopri8 solve on the
library's vector field in natural scales:
1. bare: Dopri8 with its PID controller, the end state only;
2. + samples: 201 saved samples (SaveAt ts);
3. + stops: the stop conditions as one diffrax event (lift-off, steepness, axis, domain edge),
   located by bisection;
4. + step guard: the conditions followed inside each step (`GuardedSolver`): what `simulate`
   solves;
5. the sweep's kernel: 4 solved 64 lanes at a time in rounds of 32 steps, refilled, with the
   summaries (`spherejax._sweep.chunks.summarised_rows`);
and the bare bound: the vector field alone, steps x 13 new stages times, vectorised.
Prints JSON: the time per trajectory and its ratio to the bare bound for each.

    python benchmarks/step_cost.py [--n 1024] [--repeats 3]
"""

import argparse
import json

from timing import median_time

from spherejax import runtime

DOPRI8_NEW_STAGES = 13


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=1024)
    parser.add_argument("--t1", type=float, default=100.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    runtime.start(every_core=False)
    import diffrax
    import equinox as eqx
    import jax
    import jax.numpy as jnp
    import numpy as np

    import spherejax as sj
    from spherejax._solve import kernel as _solve
    from spherejax._sweep import chunks as _chunks

    case = sj.cases.special_case(1)
    model = case.model
    rng = np.random.default_rng(0)
    y0s = jnp.asarray(np.asarray(case.y0) * (1 + 0.05 * rng.uniform(-1, 1, (args.n, 4))))
    t0, t1 = jnp.asarray(0.0), jnp.asarray(args.t1)
    ts = jnp.linspace(t0, t1, 201)
    options = _solve.SolveOptions(1e-10, 1e-12)

    def variant(samples: bool, stops: bool, guard: bool):
        @eqx.filter_jit
        def solve(y0s):
            def one(y0):
                s = _solve.SolveSetup(model, y0, t0, t1, options, ())
                solver = s.solver if guard else s.solver.solver
                saveat = diffrax.SaveAt(ts=ts) if samples else diffrax.SaveAt(t1=True)
                event = s.watch.event(1e-15, t1 - t0) if stops else None
                sol = diffrax.diffeqsolve(
                    s.terms, solver, t0, t1, _solve.FIRST_STEP, s.u0, args=s.watch,
                    saveat=saveat, stepsize_controller=s.controller,
                    max_steps=options.max_steps, throw=False, event=event,
                )  # fmt: skip
                return sol.ys[-1], sol.stats["num_steps"]

            return jax.vmap(one)(y0s)

        return solve

    pieces = {
        "bare": variant(False, False, False),
        "+ samples": variant(True, False, False),
        "+ stops": variant(True, True, False),
        "+ step guard (simulate)": variant(True, True, True),
    }
    times, steps = {}, None
    for name, solve in pieces.items():
        times[name] = median_time(lambda s=solve: jax.block_until_ready(s(y0s)), args.repeats)
        steps = float(np.mean(solve(y0s)[1]))

    kernel = eqx.filter_jit(_chunks.summarised_rows)
    times["the sweep's kernel (lanes, summaries)"] = median_time(
        lambda: jax.block_until_ready(kernel(model, {}, y0s, ts, t0, t1, options, False, ())),
        args.repeats,
    )
    evaluations = round(steps * DOPRI8_NEW_STAGES)

    @eqx.filter_jit
    def bound(ys):
        field = jax.vmap(lambda y: model.vector_field(0.0, y))
        return jax.lax.fori_loop(0, evaluations, lambda i, y: y + 1e-9 * field(y), ys)

    bare_bound = median_time(lambda: jax.block_until_ready(bound(y0s)), args.repeats)
    report = {
        name: {"per_trajectory_ms": 1e3 * t / args.n, "over_bare_bound": t / bare_bound}
        for name, t in times.items()
    }
    print(json.dumps({
        "n": args.n, "devices": 1, "mean_steps": steps, "field_evaluations": evaluations,
        "bare_bound_per_trajectory_ms": 1e3 * bare_bound / args.n, "pieces": report,
    }, indent=1))  # fmt: skip


if __name__ == "__main__":
    main()

"""Work-precision: achieved error against time per solve, for diffrax's and scipy's solvers.

Four problems of the paper: special cases 1 (the cone, to t = 100) and 6 (surface 6, to t = 10,
before it falls in at 13.5), special case 2 with drag (to t = 50) and elliptic orbit 1 (to
t = 20000, a few revolutions). Each is solved from `--rows` initial states near the paper's,
perturbed by 1 %, at relative tolerances 1e-4 ... 1e-12 (atol = rtol / 100 on the
dimensionless state; LSODA and Radau down to 1e-10):
- diffrax Tsit5, Dopri5 and Dopri8 on the library's vector field in its natural scales (as
  `simulate` solves it, without the stop conditions), vmapped over the rows: time per row;
- scipy DOP853, LSODA and Radau on the same equations in plain floats (eqs. 21-22 with the drag
  of eq. 48; checked against the library's field at the start), one row at a time.
The error is the largest difference of the end state from an rtol 1e-13 DOP853 solution, in
units of the state's natural scales. Prints JSON and draws `docs/work_precision.png`.

    python benchmarks/work_precision.py [--rows 16] [--scipy-rows 4] [--repeats 3]
"""

import argparse
import functools
import json
import math
import os
import sys
import time

from timing import median_time

from spherejax import runtime

TOLERANCES = (1e-4, 1e-6, 1e-8, 1e-10, 1e-12)
IMPLICIT_TOLERANCES = TOLERANCES[:-1]
"""LSODA and Radau stop at 1e-10: below it their steps (orders 5 and less) become too many."""
DIFFRAX = ("Tsit5", "Dopri5", "Dopri8")
SCIPY = ("DOP853", "LSODA", "Radau")


def problems():
    import spherejax as sj

    return {
        "case 1": (sj.cases.special_case(1), 100.0),
        "case 6": (sj.cases.special_case(6), 10.0),
        "case 2 with drag": (sj.cases.special_case(2, friction=True), 50.0),
        "elliptic orbit 1": (sj.cases.elliptic_orbit(1), 20_000.0),
    }


def plain_rhs(model):
    """The equations of motion in plain floats: eqs. (21)-(22), with the drag of eq. (48)."""
    s = model.surface
    a, h, n = (float(v) for v in (s.a, s.h, s.n))
    k, g, m = float(model.k), float(model.g), float(model.m)
    coeffs = [] if model.drag is None else [float(c) for c in model.drag.coeffs]

    def rhs(t, y):
        rho, rhodot, _, phidot = y
        x = rho - h
        slope = a * n * x ** (n - 1)
        curvature = a * n * (n - 1) * x ** (n - 2)
        metric = 1 + slope * slope
        speed = math.sqrt(rhodot * rhodot * metric + rho * rho * phidot * phidot)
        damping = sum(c * speed**j for j, c in enumerate(coeffs)) / (m * (1 + k))
        rhoddot = (
            -slope * curvature * rhodot**2 + rho * phidot**2 - g * slope / (1 + k)
        ) / metric - damping * rhodot
        phiddot = -2 * rhodot * phidot / rho - damping * phidot
        return [rhodot, rhoddot, phidot, phiddot]

    return rhs


def diffrax_solver(name, model, t1):
    """A compiled batched solve (y0s, rtol) -> (end states, steps) with solver `name`."""
    import diffrax
    import equinox as eqx
    import jax
    import jax.numpy as jnp

    solver = getattr(diffrax, name)()

    @eqx.filter_jit
    def solve(y0s, rtol):
        def one(y0):
            scales = model.natural_scales(y0)
            term = diffrax.ODETerm(lambda t, u, args: model.vector_field(t, u * scales) / scales)
            controller = diffrax.PIDController(rtol=rtol, atol=rtol / 100)
            sol = diffrax.diffeqsolve(
                term, solver, 0.0, t1, None, y0 / scales, stepsize_controller=controller,
                max_steps=10_000_000, throw=False,
            )  # fmt: skip
            return (
                sol.ys[-1] * scales,
                sol.stats["num_steps"],
                sol.result == diffrax.RESULTS.successful,
            )

        return jax.vmap(one)(y0s)

    return lambda y0s, rtol: jax.block_until_ready(solve(y0s, jnp.asarray(rtol)))


def scipy_solve(method, rhs, y0s, t1, rtol):
    import numpy as np
    from scipy.integrate import solve_ivp

    ends, start = [], time.perf_counter()
    for y0 in y0s:
        sol = solve_ivp(rhs, (0.0, t1), y0, method=method, rtol=rtol, atol=rtol / 100)
        ends.append(sol.y[:, -1] if sol.success else np.full(4, np.nan))
    return (time.perf_counter() - start) / len(y0s), np.array(ends)


def fastest_at(points, error):
    """The solver with the least time per row at `error` (log-log interpolation between its
    points; None where it never reaches it)."""
    import numpy as np

    best = {}
    for solver, line in points.items():
        errors = np.array([p["error"] for p in line])
        times = np.array([p["seconds_per_row"] for p in line])
        ok = np.isfinite(errors) & (errors > 0)
        if not ok.any() or errors[ok].min() > error:
            continue
        order = np.argsort(errors[ok])
        best[solver] = float(
            np.exp(np.interp(np.log(error), np.log(errors[ok][order]), np.log(times[ok][order])))
        )
    return min(best, key=best.get) if best else None, best


def draw(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 8), constrained_layout=True)
    styles = {name: ("-", "o") for name in DIFFRAX} | {name: ("--", "s") for name in SCIPY}
    for ax, (problem, points) in zip(axes.flat, results.items(), strict=True):
        for solver, line in points.items():
            x = [p["seconds_per_row"] * 1e3 for p in line]
            y = [p["error"] for p in line]
            linestyle, marker = styles[solver]
            label = solver if solver in SCIPY else f"diffrax {solver}"
            ax.loglog(x, y, linestyle=linestyle, marker=marker, label=label)
        ax.set_title(problem)
        ax.set_xlabel("time per solve [ms]")
        ax.set_ylabel("error of the end state [natural scales]")
        ax.grid(True, which="major", alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle("Work-precision, rtol 1e-4 to 1e-12 (atol = rtol / 100)")
    fig.savefig(path, dpi=130)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rows", type=int, default=16)
    parser.add_argument("--scipy-rows", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--figure", default=os.path.join("docs", "work_precision.png"))
    args = parser.parse_args()
    runtime.start(every_core=False)
    import jax
    import numpy as np

    results, summary = {}, {}
    for problem, (case, span) in problems().items():
        model, t1 = case.model, float(span or case.t1)
        rng = np.random.default_rng(0)
        y0s = np.asarray(case.y0) * (1 + 0.01 * rng.uniform(-1, 1, (args.rows, 4)))
        rhs = plain_rhs(model)
        field = np.asarray(model.vector_field(0.0, jax.numpy.asarray(y0s[0])))
        assert np.allclose(rhs(0.0, y0s[0]), field, rtol=1e-12, atol=1e-15), problem
        scales = np.stack([np.asarray(model.natural_scales(y)) for y in y0s])
        _, reference = scipy_solve("DOP853", rhs, y0s, t1, 1e-13)
        points = {}
        for name in DIFFRAX:
            print(problem, name, file=sys.stderr, flush=True)
            solve = diffrax_solver(name, model, t1)
            line = []
            for rtol in TOLERANCES:
                seconds = median_time(functools.partial(solve, y0s, rtol), args.repeats)
                ends, steps, ok = (np.asarray(v) for v in solve(y0s, rtol))
                error = float(np.max(np.abs(ends - reference) / scales)) if ok.all() else math.nan
                line.append(dict(rtol=rtol, seconds_per_row=seconds / args.rows, error=error,
                                 mean_steps=float(steps.mean())))  # fmt: skip
            points[name] = line
        few = slice(0, args.scipy_rows)
        for method in SCIPY:
            line = []
            print(problem, method, file=sys.stderr, flush=True)
            for rtol in TOLERANCES if method == "DOP853" else IMPLICIT_TOLERANCES:
                seconds, ends = scipy_solve(method, rhs, y0s[few], t1, rtol)
                error = float(np.max(np.abs(ends - reference[few]) / scales[few]))
                line.append(dict(rtol=rtol, seconds_per_row=seconds, error=error))
            points[method] = line
        results[problem] = points
        summary[problem] = {
            f"fastest at error {e:g}": fastest_at(points, e)[0] for e in (1e-6, 1e-9, 1e-11)
        }
    draw(results, args.figure)
    print(json.dumps({"devices": jax.device_count(), "rows": args.rows, "summary": summary,
                      "results": results, "figure": args.figure}, indent=1))  # fmt: skip


if __name__ == "__main__":
    main()

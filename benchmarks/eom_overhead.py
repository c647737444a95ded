"""Cost of the autodiff equations of motion against a hand-written closed form, in one solver.

4000 initial conditions near special case 1, vmapped, integrated to t = 100 with Dopri8 at
rtol 1e-10, atol 1e-12 on the same dimensionless state that `sj.simulate` uses. Three vector
fields: the library's (one linearisation of dL/dqdot, 2x2 solved in closed form), a plain
`jax.hessian` formulation, and the paper's closed form (eqs. 21-22). The general model
`RollingBall(Revolution(profile))` solves the same problem in (x, xdot, y, ydot), its raw field
and through `simulate`, against `RollingSphere` (goal: at most 1.3x). The marble
(`rolling="marble"`, the spin as a fifth state, started without spin) is timed against the
rubber ball on the same surface, for both models (goal: at most 1.3x); its path differs from the
rubber ball's, so its step counts are reported beside its times. The model parameters are
runtime inputs of the compiled solve, as they are when a user fits or sweeps them; a second closed
form with the parameters baked in as Python constants shows what constant folding adds (jnp.power
with a constant integer exponent becomes multiplications). Prints JSON.

    python benchmarks/eom_overhead.py [--n 4000] [--t1 100] [--repeats 3]
"""

import argparse
import functools
import json
import os
import platform
import statistics
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import spherejax as sj  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
from helpers import closed_form_vector_field  # noqa: E402


def hessian_field(model, y):
    """The textbook formulation: M = hessian in qdot, mixed term by jacfwd, LU solve."""
    q, qdot = y[0::2], y[1::2]
    lag = model.lagrangian
    mass = jax.hessian(lag, argnums=1)(q, qdot)
    mixed = jax.jacfwd(jax.grad(lag, argnums=1), argnums=0)(q, qdot) @ qdot
    qddot = jnp.linalg.solve(mass, jax.grad(lag, argnums=0)(q, qdot) - mixed)
    return jnp.stack([qdot[0], qddot[0], qdot[1], qddot[1]])


def make_solver(model, field, t1, rtol, atol):
    """A compiled vmapped solve of `field(params, y)`; params are an argument, not constants."""

    @eqx.filter_jit
    def solve(params, y0s):
        def one(y0):
            scales = model.natural_scales(y0)
            sol = diffrax.diffeqsolve(
                diffrax.ODETerm(lambda t, u, args: field(params, u * scales) / scales),
                diffrax.Dopri8(),
                0.0,
                t1,
                None,
                y0 / scales,
                saveat=diffrax.SaveAt(t1=True),
                stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
                max_steps=100_000,
                throw=False,
            )
            return sol.ys[0] * scales, sol.stats["num_steps"]

        return jax.vmap(one)(y0s)

    return solve


def timed(run):
    """Seconds of one call of `run`, blocked until its result is ready."""
    start = time.perf_counter()
    out = jax.block_until_ready(run())
    return time.perf_counter() - start, out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=4000)
    parser.add_argument("--t1", type=float, default=100.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    case = sj.cases.special_case(1)
    model = case.model
    rng = np.random.default_rng(0)
    y0s = jnp.asarray(case.y0 * (1 + 0.05 * rng.uniform(-1, 1, size=(args.n, 4))))
    constants = dict(a=1.0, h=0.0, n=1.0, k=0.4, g=1.0)
    arrays = {key: jnp.asarray(value) for key, value in constants.items()}
    fields = {  # name: (field(params, y), params)
        "autodiff": (lambda mdl, y: mdl.vector_field(0.0, y), model),
        "hessian": (hessian_field, model),
        "closed_form": (lambda p, y: closed_form_vector_field(y, xp=jnp, **p), arrays),
        "closed_form_constant_exponents": (
            lambda p, y: closed_form_vector_field(y, xp=jnp, **constants),
            arrays,
        ),
    }
    runs = {
        name: functools.partial(make_solver(model, field, args.t1, 1e-10, 1e-12), params, y0s)
        for name, (field, params) in fields.items()
    }
    # The same problem for the general model: the surface as z(x, y), the state (x, xdot, y, ydot).
    ball = sj.RollingBall(sj.Revolution(model.surface), k=model.k, g=model.g, m=model.m)
    rho, rhodot, phi, phidot = (y0s[:, i] for i in range(4))
    cartesian = jnp.stack(
        [
            rho * jnp.cos(phi),
            rhodot * jnp.cos(phi) - rho * phidot * jnp.sin(phi),
            rho * jnp.sin(phi),
            rhodot * jnp.sin(phi) + rho * phidot * jnp.cos(phi),
        ],
        axis=1,
    )
    ball_field = make_solver(ball, lambda mdl, y: mdl.vector_field(0.0, y), args.t1, 1e-10, 1e-12)
    runs["ball_autodiff"] = functools.partial(ball_field, ball, cartesian)
    # The marble on the same surfaces, started without spin.
    spinless = jnp.zeros((args.n, 1))
    marbles = {
        "marble_polar": (
            sj.RollingSphere(model.surface, model.k, model.g, model.m, rolling="marble"),
            y0s,
        ),
        "marble_ball": (
            sj.RollingBall(ball.surface, ball.k, ball.g, ball.m, rolling="marble"),
            cartesian,
        ),
    }
    for name, (marble, y0) in marbles.items():
        solve = make_solver(marble, lambda mdl, y: mdl.vector_field(0.0, y), args.t1, 1e-10, 1e-12)
        runs[name] = functools.partial(solve, marble, jnp.concatenate([y0, spinless], axis=1))
    # The library's own entry point, with its stop conditions (lift-off, singular centre, ...).
    runs["simulate"] = lambda: sj.simulate(model, y0s, args.t1, num_points=2)
    runs["simulate_ball"] = lambda: sj.simulate(ball, cartesian, args.t1, num_points=2)
    outputs = {name: jax.block_until_ready(run()) for name, run in runs.items()}  # compile
    # Round-robin repeats, so that the machine's noise falls on every field alike.
    times = {name: [] for name in runs}
    for _ in range(args.repeats):
        for name, run in runs.items():
            seconds, outputs[name] = timed(run)
            times[name].append(seconds)
    results, finals = {}, {}
    for name, out in outputs.items():
        final, steps = (out.y_end, out.num_steps) if name.startswith("simulate") else out
        final = np.asarray(final)
        if name not in ("ball_autodiff", "simulate_ball", "marble_ball"):  # (rho, phi) -> (x, y)
            final = np.stack([final[:, 0] * np.cos(final[:, 2]), final[:, 0] * np.sin(final[:, 2])])
        else:
            final = np.stack([final[:, 0], final[:, 2]])
        finals[name] = np.asarray(final)
        results[name] = {
            "seconds_median": statistics.median(times[name]),
            "mean_steps": float(np.mean(steps)),
            "total_steps": int(np.sum(steps)),
        }
    results["simulate"]["statuses"] = outputs["simulate"].message
    results["simulate_ball"]["statuses"] = outputs["simulate_ball"].message
    scale = np.max(np.abs(finals["closed_form"]))
    for name in finals:  # the final contact position (x, y), relative to the largest |x|, |y|
        if name.startswith("marble"):
            continue  # other physics: no closed form to compare with
        diff = np.abs(finals[name] - finals["closed_form"]) / scale
        results[name]["max_scaled_position_diff_vs_closed_form"] = float(np.max(diff))
    base = results["closed_form"]["seconds_median"]
    report = {
        "benchmark": "eom_overhead",
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform()},
        "device": str(jax.devices()[0]),
        "jax": jax.__version__,
        "diffrax": diffrax.__version__,
        "n": args.n,
        "t1": args.t1,
        "rtol": 1e-10,
        "atol": 1e-12,
        "repeats": args.repeats,
        "fields": results,
        "ratio_autodiff_over_closed_form": results["autodiff"]["seconds_median"] / base,
        "ratio_hessian_over_closed_form": results["hessian"]["seconds_median"] / base,
        "ratio_autodiff_over_constant_folded_closed_form": results["autodiff"]["seconds_median"]
        / results["closed_form_constant_exponents"]["seconds_median"],
        "ratio_simulate_over_closed_form": results["simulate"]["seconds_median"] / base,
        "goal_ratio": 1.1,
        "ratio_ball_over_sphere_field": results["ball_autodiff"]["seconds_median"]
        / results["autodiff"]["seconds_median"],
        "ratio_ball_over_sphere_simulate": results["simulate_ball"]["seconds_median"]
        / results["simulate"]["seconds_median"],
        "goal_ratio_ball": 1.3,
        "ratio_marble_over_rubber_polar_field": results["marble_polar"]["seconds_median"]
        / results["autodiff"]["seconds_median"],
        "ratio_marble_over_rubber_ball_field": results["marble_ball"]["seconds_median"]
        / results["ball_autodiff"]["seconds_median"],
        "ratio_marble_over_rubber_per_step_polar": (
            results["marble_polar"]["seconds_median"] / results["marble_polar"]["total_steps"]
        )
        / (results["autodiff"]["seconds_median"] / results["autodiff"]["total_steps"]),
        "ratio_marble_over_rubber_per_step_ball": (
            results["marble_ball"]["seconds_median"] / results["marble_ball"]["total_steps"]
        )
        / (results["ball_autodiff"]["seconds_median"] / results["ball_autodiff"]["total_steps"]),
        "goal_ratio_marble": 1.3,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()

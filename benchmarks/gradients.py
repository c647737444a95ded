"""Cost of the gradient of a trajectory loss, relative to one forward solve, by mode.

The loss is `fit_trajectory`'s: squared position residuals of special case 1 with drag at 200
times over 30 s, as a function of every model parameter (a, h, n, k, g, m, c1) and the initial
state: 11 inputs. Compared in one run, each compiled first, median of repeats:
- the forward solve alone;
- reverse mode (`jax.grad`) through diffrax's RecursiveCheckpointAdjoint with its default
  checkpoints and with checkpoints for every step (no recomputation);
- forward mode (`jax.jacfwd`, 11 tangents) through `diffrax.ForwardMode`;
- the residual Jacobian (200 x 2 rows) that Levenberg-Marquardt needs, forward mode.
Gradients are checked against each other. Prints JSON.

    python benchmarks/gradients.py [--repeats 5]
"""

import argparse
import json
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import spherejax as sj  # noqa: E402
from spherejax._fit import trajectory_fit  # noqa: E402

PATHS = ("surface.a", "surface.h", "surface.n", "k", "g", "m", "drag.coeffs")


def _median(fn, repeats):
    jax.block_until_ready(fn())
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    case = sj.cases.special_case(1, friction=True)
    t_obs = jnp.linspace(0.0, 30.0, 200)
    truth = sj.simulate(case.model, case.y0, 30.0, ts=t_obs)
    observed = jnp.stack([truth.x, truth.y], axis=-1) + 1e-4
    positions = trajectory_fit._position_residuals(t_obs, observed)
    assert set(PATHS) <= set(sj.parameter_paths(case.model))
    theta = jnp.concatenate([jnp.ravel(sj.get_parameter(case.model, p)) for p in PATHS] + [case.y0])

    def residuals(theta, adjoint):
        model = sj.with_parameters(case.model, dict(zip(PATHS[:-1], theta[:6], strict=True)))
        model = sj.with_parameters(model, {"drag.coeffs": theta[6:7]})
        return positions(model, theta[7:], adjoint)

    def loss(adjoint):
        return lambda theta: 0.5 * jnp.sum(residuals(theta, adjoint) ** 2)

    steps = int(sj.simulate(case.model, case.y0, 30.0, ts=t_obs).num_steps)
    variants = {
        "forward_solve": eqx.filter_jit(loss(None)),
        "reverse_default_checkpoints": eqx.filter_jit(jax.grad(loss(None))),
        "reverse_checkpoint_every_step": eqx.filter_jit(
            jax.grad(loss(diffrax.RecursiveCheckpointAdjoint(checkpoints=steps + 1)))
        ),
        "forward_mode_jacfwd": eqx.filter_jit(jax.jacfwd(loss(diffrax.ForwardMode()))),
        "residual_jacobian_forward": eqx.filter_jit(
            jax.jacfwd(lambda t: residuals(t, diffrax.ForwardMode()))
        ),
    }
    times = {name: _median(lambda f=f: f(theta), args.repeats) for name, f in variants.items()}
    grads = {name: np.asarray(variants[name](theta)) for name in list(variants)[1:4]}
    reference = grads["forward_mode_jacfwd"]
    agreement = {
        name: float(np.max(np.abs(g - reference)) / np.max(np.abs(reference)))
        for name, g in grads.items()
    }
    base = times["forward_solve"]
    print(
        json.dumps(
            {
                "inputs": len(theta),
                "residuals": 2 * t_obs.size,
                "solver_steps": steps,
                "seconds": times,
                "cost_over_forward_solve": {k: v / base for k, v in times.items()},
                "goal": 3.0,
                "max_difference_to_forward_mode_over_largest_component": agreement,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()

"""A measured height map against its analytic surface: `GridSurface` vs `HeightField`.

The landscape z = 0.3 x^2 + 0.2 y^2 + 0.1 x y + 0.05 x^3 - 0.2 exp(-((x - 0.5)^2 + (y + 0.3)^2)
/ 0.5) as a JAX function and sampled on grids of several spacings (`GridSurface`'s spline of
degree 7), N starts rolled to t1 in one batched `sj.simulate` each, at rtol 1e-10. Prints JSON:
the median time of each, the steps, the largest difference of the final contact point from the
analytic surface's (the interpolation's error), and from each surface's own solve at rtol 1e-13
(the integration's error).

    python benchmarks/height_fields.py [--n 256] [--t1 20] [--repeats 3]
"""

import argparse
import json
import os
import platform
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import spherejax as sj  # noqa: E402


def landscape(x, y):
    return (
        0.3 * x**2 + 0.2 * y**2 + 0.1 * x * y + 0.05 * x**3
        - 0.2 * jnp.exp(-((x - 0.5) ** 2 + (y + 0.3) ** 2) / 0.5)
    )  # fmt: skip


def grid_surface(points: int) -> sj.GridSurface:
    x, y = np.linspace(-2.5, 2.5, points), np.linspace(-2.4, 2.4, points + 3)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    return sj.GridSurface(x, y, np.asarray(landscape(xx, yy)))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=256)
    parser.add_argument("--t1", type=float, default=20.0)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    y0s = np.stack(
        [
            rng.uniform(-0.8, 0.8, args.n),
            rng.uniform(-0.3, 0.3, args.n),
            rng.uniform(-0.8, 0.8, args.n),
            rng.uniform(-0.3, 0.3, args.n),
        ],
        axis=1,
    )
    surfaces = {"height_field": sj.HeightField(lambda x, y, p: landscape(x, y))}
    surfaces |= {f"grid_{points}": grid_surface(points) for points in (51, 101, 201)}
    models = {name: sj.RollingBall(surface, k=0.4, g=1.0) for name, surface in surfaces.items()}

    def run(model):
        traj = sj.simulate(model, y0s, args.t1, num_points=2)
        return jax.block_until_ready(traj)

    outputs = {name: run(model) for name, model in models.items()}  # compile
    times = {name: [] for name in models}
    for _ in range(args.repeats):
        for name, model in models.items():
            start = time.perf_counter()
            outputs[name] = run(model)
            times[name].append(time.perf_counter() - start)
    exact = np.asarray(outputs["height_field"].y_end)
    results = {}
    for name, traj in outputs.items():
        final = np.asarray(traj.y_end)
        tight = sj.simulate(models[name], y0s, args.t1, num_points=2, rtol=1e-13, atol=1e-15)
        results[name] = {
            "seconds_median": statistics.median(times[name]),
            "mean_steps": float(np.mean(traj.num_steps)),
            "statuses": traj.message,
            "max_final_position_diff": float(np.max(np.abs(final[:, ::2] - exact[:, ::2]))),
            "max_final_position_error_vs_own_rtol_1e-13": float(
                np.max(np.abs(final[:, ::2] - np.asarray(tight.y_end)[:, ::2]))
            ),
        }
    base = results["height_field"]["seconds_median"]
    report = {
        "benchmark": "height_fields",
        "machine": {"cpu_count": os.cpu_count(), "platform": platform.platform()},
        "device": str(jax.devices()[0]),
        "jax": jax.__version__,
        "n": args.n,
        "t1": args.t1,
        "rtol": 1e-10,
        "atol": 1e-12,
        "repeats": args.repeats,
        "surfaces": results,
        "ratios_over_height_field": {n: r["seconds_median"] / base for n, r in results.items()},
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()

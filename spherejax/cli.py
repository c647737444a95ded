"""The `spherejax` command. It owns its process, so it enables float64 before JAX computes."""

import argparse
import json
import os
import pathlib
import sys
import time


def _demo(args: argparse.Namespace) -> int:
    import jax.numpy as jnp

    from . import cases, plot, simulate

    case = cases.special_case(1)
    t1 = case.t1 if args.t1 is None else args.t1
    simulate(case.model, case.y0, t1, num_points=args.num_points).ys.block_until_ready()  # compile
    start = time.perf_counter()
    traj = simulate(case.model, case.y0, t1, num_points=args.num_points)
    traj.ys.block_until_ready()
    seconds = time.perf_counter() - start
    energy, lz = traj.energy, traj.angular_momentum
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figures = {
        "case1_orbit_xy.png": plot.orbit_xy(traj, f"{case.name}, t = {t1:g} s"),
        "case1_trajectory_3d.png": plot.trajectory_3d(traj, f"{case.name} on the cone"),
    }
    for name, fig in figures.items():
        fig.savefig(out / name, dpi=110, bbox_inches="tight")
    summary = {
        "case": case.name,
        "status": traj.message,
        "t_end": float(traj.t_end),
        "num_steps": int(traj.num_steps),
        "energy_drift_relative": float(jnp.max(jnp.abs(energy / energy[0] - 1))),
        "angular_momentum_drift_relative": float(jnp.max(jnp.abs(lz / lz[0] - 1))),
        "wall_time_s": seconds,
        "figures": [str(out / name) for name in figures],
    }
    print(json.dumps(summary, indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spherejax", description="Simulate a sphere rolling without slipping on a surface."
    )
    commands = parser.add_subparsers(dest="command", required=True)
    demo = commands.add_parser(
        "demo", help="simulate special case 1, write its figures and print a summary"
    )
    demo.add_argument("--out", default="figures", help="folder for the PNGs (default: figures)")
    demo.add_argument("--t1", type=float, default=None, help="duration in s (default: 400)")
    demo.add_argument("--num-points", type=int, default=4001, help="samples (default: 4001)")
    demo.set_defaults(run=_demo)
    return parser


def use_every_core() -> None:
    """Make each CPU core an XLA host device (so sweeps shard over them), unless set already.

    XLA reads the flag when JAX first creates its CPU backend, so this must run before any
    computation; it does nothing once the backend exists.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        count = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    use_every_core()
    import jax

    jax.config.update("jax_enable_x64", True)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())

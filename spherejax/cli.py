"""The `spherejax` command. It owns its process: it enables float64 and one XLA device per core.

    spherejax reproduce --out DIR             every case and orbit of the paper, audited
    spherejax simulate (CONFIG.toml | --case C) [--friction] [--t1 T] [--plot F] [--animate F]
                       [--json] [--out F.csv|F.npz]
    spherejax sweep CONFIG.toml               a resumable sweep into a zarr store
    spherejax fit CONFIG.toml [--plot F]      fitted parameters as JSON (exit 1: not converged)

A configuration error exits with code 2 and one line naming the file, the key and what is
allowed (see `spherejax._config` for the sections).
"""

import argparse
import json
import os
import pathlib
import sys
import time

EPILOG = """configuration files (TOML): [surface] a, h, n; [sphere] k, m, g; [drag] coeffs;
[initial] rho, rhodot, phi, phidot; [run] t1, num_points, rtol, atol;
[sweep] store, chunk_size, num_points, resume, [sweep.axes] name = [values] | {start, stop, num}
(names: rho, rhodot, phi, phidot or parameter paths such as "surface.a");
[fit] kind = "orbit" | "trajectory", params, fit_y0, steps, method, data (CSV of t,x,y[,z]),
[fit.target] semi_major_axis, eccentricity, GM, periapsis_angle. Examples: examples/*.toml."""


def use_every_core() -> None:
    """Make each CPU core an XLA host device (so sweeps shard over them), unless set already.

    XLA reads the flag when JAX first creates its CPU backend, so this must run before any
    computation; it does nothing once the backend exists.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" not in flags:
        count = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
        os.environ["XLA_FLAGS"] = f"{flags} --xla_force_host_platform_device_count={count}".strip()


def _reproduce(args) -> int:
    from ._reproduce import reproduce

    start = time.perf_counter()
    rows = reproduce(args.out, t_scale=args.t_scale, num_points=args.num_points)
    figures = sum(len(row["figures"]) for row in rows)
    seconds = time.perf_counter() - start
    print(f"wrote {figures} figures and {args.out}/summary.md in {seconds:.1f} s")
    return 0


def _case_or_config(args):
    from . import _config, cases

    if (args.config is None) == (args.case is None):
        raise _config.ConfigError("simulate needs either CONFIG.toml or --case C (not both)")
    if args.case is not None:
        try:
            case = cases.special_case(args.case, friction=args.friction)
        except ValueError as error:
            raise _config.ConfigError(f"--case {args.case}: {error}") from None
        return case.name, case.model, case.y0, {"t1": case.t1}
    config = _config.load(args.config)
    model, y0 = _config.model_and_state(config)
    run = dict(config.get("run", {}))
    if "t1" not in run:
        raise _config.ConfigError(f"{args.config}: missing run.t1")
    return str(args.config), model, y0, run


def _simulate(args) -> int:
    import numpy as np

    from . import plot
    from ._integrate import simulate
    from ._reproduce import trajectory_summary

    name, model, y0, run = _case_or_config(args)
    t1 = run.pop("t1") if args.t1 is None else args.t1
    run.pop("t1", None)
    run.setdefault("num_points", args.num_points)
    start = time.perf_counter()
    traj = simulate(model, y0, t1, **run)
    traj.ys.block_until_ready()
    summary = {"run": name, **trajectory_summary(traj), "wall_time_s": time.perf_counter() - start}
    if args.plot:
        plot.orbit_xy(traj, f"{name}, t = {float(traj.t_end):.5g} s").savefig(
            args.plot, dpi=110, bbox_inches="tight"
        )
    if args.animate:
        plot.animate(traj, args.animate)
    if args.out:
        columns = np.column_stack([np.asarray(traj.t), np.asarray(traj.ys)])
        if args.out.endswith(".npz"):
            np.savez(args.out, t=columns[:, 0], ys=columns[:, 1:], status=int(traj.status))
        else:
            np.savetxt(args.out, columns, delimiter=",", header="t,rho,rhodot,phi,phidot")
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{name}: {summary['status']}")
    return 0


def _sweep(args) -> int:
    import numpy as np

    from . import _config
    from ._params import parameter_paths
    from ._sweep import sweep, sweep_grid
    from ._types import STATE_NAMES

    config = _config.load(args.config)
    model, y0 = _config.model_and_state(config)
    settings = dict(config.get("sweep", {}))
    if "axes" not in settings or "t1" not in config.get("run", {}):
        raise _config.ConfigError(f"{args.config}: a sweep needs sweep.axes and run.t1")
    axes = {}
    for name, spec in settings.pop("axes").items():
        if name not in STATE_NAMES and name not in parameter_paths(model):
            allowed = ", ".join(STATE_NAMES + parameter_paths(model))
            raise _config.ConfigError(
                f"{args.config}: unknown sweep axis {name}; allowed: {allowed}"
            )
        axes[name] = np.linspace(**spec) if isinstance(spec, dict) else spec
    y0s, params = sweep_grid(y0, axes)
    run = config["run"]
    store = settings.pop("store", None)
    if store is not None:
        store = str((args.config.parent / store).resolve())
    result = sweep(
        model, y0s, run["t1"], params=params, store=store, progress=not args.no_progress,
        rtol=run.get("rtol", 1e-10), atol=run.get("atol", 1e-12), **settings,
    )  # fmt: skip
    print(json.dumps({"store": store, "rows": len(result), "statuses": result.counts()}))
    return 0


def _fit(args) -> int:
    import numpy as np

    from . import _config, fit, kepler, plot

    config = _config.load(args.config)
    model, y0 = _config.model_and_state(config)
    settings = dict(config.get("fit", {}))
    kind = settings.pop("kind", "orbit")
    options = {k: settings[k] for k in ("params", "fit_y0", "steps", "method") if k in settings}
    t_obs = xy_obs = None
    if kind == "orbit":
        if "target" not in settings:
            raise _config.ConfigError(f"{args.config}: an orbit fit needs [fit.target]")
        try:
            target = kepler.KeplerOrbit(**settings["target"])
        except ValueError as error:
            raise _config.ConfigError(f"{args.config}: fit.target: {error}") from None
        result = fit.fit_to_orbit(model, y0, target, progress=not args.no_progress, **options)
    else:
        if "data" not in settings:
            raise _config.ConfigError(f"{args.config}: a trajectory fit needs fit.data")
        data_path = args.config.parent / settings["data"]
        try:
            data = np.loadtxt(data_path, delimiter=",", comments="#", ndmin=2)
        except (OSError, ValueError) as error:
            raise _config.ConfigError(f"{args.config}: fit.data: {error}") from None
        t_obs, xy_obs = data[:, 0], data[:, 1:]
        result = fit.fit_trajectory(
            model, y0, t_obs, xy_obs, progress=not args.no_progress, **options
        )
    if args.plot:
        plot.fit_diagnostics(result, t_obs, xy_obs).savefig(args.plot, dpi=110)
    report = {
        "converged": result.converged,
        "message": result.message,
        "steps": result.steps,
        "loss": result.loss,
        "values": {k: np.asarray(v).tolist() for k, v in result.values.items()},
    }
    if result.stderr is not None:
        report["stderr"] = {k: float(v) for k, v in result.stderr.items()}
    print(json.dumps(report))
    return 0 if result.converged else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="spherejax",
        description="Simulate, sweep and fit a sphere rolling without slipping on a surface.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    commands = parser.add_subparsers(dest="command", required=True)
    rep = commands.add_parser("reproduce", help="every case and orbit of the paper, audited")
    rep.add_argument("--out", default="figures", help="folder for PNGs and summary.md")
    rep.add_argument("--t-scale", type=float, default=1.0, help="fraction of each duration")
    rep.add_argument("--num-points", type=int, default=4001, help="samples per run")
    rep.set_defaults(run=_reproduce)

    sim = commands.add_parser("simulate", help="one run from a config file or a paper case")
    sim.add_argument("config", nargs="?", type=pathlib.Path, default=None)
    sim.add_argument("--case", help="a special case: 1-7 or 1a")
    sim.add_argument("--friction", action="store_true", help="with the paper's air drag")
    sim.add_argument("--t1", type=float, default=None, help="duration in s")
    sim.add_argument("--num-points", type=int, default=4001, help="samples (default 4001)")
    sim.add_argument("--plot", help="write the x-y orbit to this PNG")
    sim.add_argument("--animate", help="write an animation (.gif, or .mp4 with ffmpeg)")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")
    sim.add_argument("--out", help="write the samples as CSV or .npz")
    sim.set_defaults(run=_simulate)

    swp = commands.add_parser("sweep", help="a sweep described by a config file")
    swp.add_argument("config", type=pathlib.Path)
    swp.add_argument("--no-progress", action="store_true")
    swp.set_defaults(run=_sweep)

    fit = commands.add_parser("fit", help="a fit described by a config file")
    fit.add_argument("config", type=pathlib.Path)
    fit.add_argument("--plot", help="write a diagnostic figure to this PNG")
    fit.add_argument("--no-progress", action="store_true")
    fit.set_defaults(run=_fit)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    use_every_core()
    import jax

    jax.config.update("jax_enable_x64", True)
    from ._config import ConfigError

    try:
        return args.run(args)
    except ConfigError as error:
        print(f"spherejax: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

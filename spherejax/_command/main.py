"""The `spherejax` command. It owns its process: float64, one XLA device per core, and JAX's
persistent compilation cache (`spherejax.runtime.start`).

    spherejax reproduce --out DIR             every case and orbit of the paper, audited
    spherejax simulate (CONFIG.toml | --case C | --model FILE [--y0 V,...]) [--friction]
                       [--t1 T] [--plot F] [--animate F] [--json] [--out F.csv|F.npz|F.nc]
    spherejax sweep CONFIG.toml [--plot F [--plot-field NAME]] [--scheduler ADDRESS]
                                              a resumable sweep into a zarr store
    spherejax fit CONFIG.toml [--plot F] [--save FILE]
                                              fitted parameters as JSON (the fit to FILE)

Exit codes: 0 for a result (also a physical stop such as LIFTOFF); 1 for a numerical failure
(MAX_STEPS, NONFINITE) or a fit that did not converge; 2 for bad input, with one line naming
the file or option, the key and what is allowed (see `spherejax._command.config` for the sections).
"""

import argparse
import contextlib
import json
import math
import pathlib
import sys
import time
import warnings

from .._core.status import NUMERICAL_FAILURES, Status
from .config import ConfigError
from .outputs import check_output, write_figure, write_samples
from .saved import check_save, numbers, saved_model

EPILOG = """configuration files (TOML): [surface] kind = "power" | "revolution" | "paraboloid" |
"grid", a, h, n, b, file (grid: NPZ of x, y, z or CSV of x,y,z rows); [sphere] k, m, g,
mu_static, rolling_resistance, radius, rolling = "rubber" | "marble"; [drag] coeffs; [initial]
rho, rhodot, phi, phidot (power) or x, xdot, y, ydot, and spin (marble);
[run] t1, num_points, rtol, atol, max_steps;
[sweep] store, chunk_size, num_points, resume, [sweep.axes] name = [values] | {start, stop, num}
(names: state components or parameter paths such as "surface.a");
[fit] kind = "orbit" | "trajectory", params, fit_y0, steps, method, data (CSV of t,x,y[,z]),
[fit.target] semi_major_axis, eccentricity, GM, periapsis_angle. Examples: examples/*.toml.
Exit codes: 0 a result, 1 a numerical failure or an unconverged fit, 2 bad input."""

PACKAGE = pathlib.Path(__file__).resolve().parent.parent
"""The package folder: a ValueError raised by a module under it is a check of the user's values."""


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _samples(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 2:
        raise argparse.ArgumentTypeError(f"must be an integer >= 2, got {text!r}")
    return value


class _Parser(argparse.ArgumentParser):
    """argparse with the one-line errors (exit 2) that the README promises."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


@contextlib.contextmanager
def _user_values(source: str):
    """Report a ValueError raised by spherejax's own checks of the user's values as a
    ConfigError; any other error (one from inside JAX, say) keeps its traceback."""
    try:
        yield
    except ConfigError:
        raise
    except ValueError as error:
        frame = error.__traceback__
        while frame.tb_next is not None:
            frame = frame.tb_next
        if not pathlib.Path(frame.tb_frame.f_code.co_filename).resolve().is_relative_to(PACKAGE):
            raise
        raise ConfigError(f"{source}: {str(error).splitlines()[0]}") from None


def _reproduce(args) -> int:
    from .reproduce import reproduce

    start = time.perf_counter()
    samples = {} if args.num_points is None else {"num_points": args.num_points}
    rows = reproduce(args.out, t_scale=args.t_scale, **samples)
    figures = sum(len(row["figures"]) for row in rows)
    seconds = time.perf_counter() - start
    print(f"wrote {figures} figures and {args.out}/summary.md in {seconds:.1f} s")
    return 0


def _case_or_config(args):
    from .._models import cases
    from . import config as _config

    if sum(x is not None for x in (args.config, args.case, args.model)) != 1:
        raise ConfigError("simulate needs one of CONFIG.toml, --case C or --model FILE")
    if args.model is not None:
        return saved_model(args)
    if args.case is not None:
        try:
            case = cases.special_case(args.case, friction=args.friction)
        except ValueError as error:
            raise ConfigError(f"--case {args.case}: {error}") from None
        return case.name, case.model, case.y0, {"t1": case.t1}
    config = _config.load(args.config)
    model, y0 = _config.model_and_state(config)
    run = dict(config.get("run", {}))
    if "t1" not in run:
        raise ConfigError(f"{args.config}: missing run.t1")
    return str(args.config), model, y0, run


def _simulate(args) -> int:
    from .._solve.simulate import simulate_to_end
    from .reproduce import trajectory_summary

    outputs = {"--out": args.out, "--plot": args.plot, "--animate": args.animate}
    paths = {flag: check_output(flag, path) for flag, path in outputs.items() if path}
    name, model, y0, run = _case_or_config(args)
    t1 = run.pop("t1") if args.t1 is None else args.t1
    run.pop("t1", None)
    if args.num_points is not None:
        run["num_points"] = args.num_points
    run.setdefault("num_points", 4001)
    start = time.perf_counter()
    with _user_values(name):
        traj = simulate_to_end(model, y0, t1, **run)
    traj.ys.block_until_ready()
    seconds = time.perf_counter() - start
    status = Status(int(traj.status))
    if status in NUMERICAL_FAILURES:  # exit 1, and no statistics of samples it did not reach
        advice = " (In a config file: [run] max_steps.)" * (status == Status.MAX_STEPS)
        print(f"spherejax: {name}: {traj.message}{advice}", file=sys.stderr)
        report = {"run": name, "status": traj.message, "t_end": float(traj.t_end)}
        report |= {"num_steps": int(traj.num_steps), "wall_time_s": seconds}
        if args.json:
            print(json.dumps(report))
        return 1
    summary = {"run": name, **trajectory_summary(traj), "wall_time_s": seconds}
    if "--plot" in paths or "--animate" in paths:
        from .._plot import figures as plot  # matplotlib: imported only to draw
        from .._plot.animation import animate

        if "--plot" in paths:
            write_figure(plot.orbit_xy(traj, name), paths["--plot"])
        if "--animate" in paths:
            animate(traj, paths["--animate"])
    if "--out" in paths:
        write_samples(traj, paths["--out"])
    print(json.dumps(summary) if args.json else f"{name}: {summary['status']}")
    return 0


def _sweep_axes(config, model) -> dict:
    import numpy as np

    from .._models.params import parameter_paths

    axes = {}
    for name, spec in config["sweep"]["axes"].items():
        if name not in model.state_names and name not in parameter_paths(model):
            allowed = ", ".join(model.state_names + parameter_paths(model))
            raise ConfigError(f"{config['_path']}: unknown sweep axis {name}; allowed: {allowed}")
        axes[name] = np.linspace(**spec) if isinstance(spec, dict) else np.asarray(spec, float)
    return axes


def _dask_client(address: str, store: str | None):
    """A client of the Dask scheduler at `address`, or a ConfigError (exit 2) saying why not."""
    if store is None:
        raise ConfigError("--scheduler: a sweep on a Dask cluster needs [sweep] store")
    try:
        from distributed import Client
    except ImportError:
        raise ConfigError(
            "--scheduler needs dask.distributed: pip install 'spherejax[cluster]'"
        ) from None
    try:
        return Client(address, timeout="10s")
    except (OSError, ValueError, TypeError) as error:
        raise ConfigError(f"--scheduler {address}: no Dask scheduler there ({error})") from None


def _sweep(args) -> int:
    from .._plot.sweep_map import sweep_map
    from .._sweep.store import StoreMismatchError
    from .._sweep.sweep import sweep, sweep_grid
    from . import config as _config

    plot_path = check_output("--plot", args.plot) if args.plot else None
    config = _config.load(args.config)
    model, y0 = _config.model_and_state(config)
    settings = {k: v for k, v in config.get("sweep", {}).items() if k != "axes"}
    if "axes" not in config.get("sweep", {}) or "t1" not in config.get("run", {}):
        raise ConfigError(f"{args.config}: a sweep needs sweep.axes and run.t1")
    axes = _sweep_axes(config, model)
    if args.plot_field is not None:
        known = ["t_end", "num_steps", *model.summary_units()]
        if args.plot_field not in known:
            raise ConfigError(
                f"--plot-field {args.plot_field}: not a summary; one of {', '.join(known)}"
            )
        if plot_path is None:
            raise ConfigError("--plot-field NAME needs --plot FILE to draw it in")
    if plot_path is not None and not 1 <= len(axes) <= 3:
        raise ConfigError(f"{args.config}: --plot draws one to three sweep axes, not {len(axes)}")
    y0s, params = sweep_grid(y0, axes, model=model)
    run = {k: v for k, v in config["run"].items() if k != "num_points"}
    store = settings.pop("store", None)
    if store is not None:
        store = str((args.config.parent / store).resolve())
    client = _dask_client(args.scheduler, store) if args.scheduler else None
    with _user_values(str(args.config)), client or contextlib.nullcontext():
        try:
            result = sweep(
                model, y0s, run.pop("t1"), params=params, store=store,
                progress=not args.no_progress, client=client, **run, **settings,
            )  # fmt: skip
        except StoreMismatchError as error:
            raise ConfigError(
                f"{args.config}: the store {store} holds another sweep (differing: "
                f"{error.differ}); set resume = false in [sweep] to overwrite it, or give "
                "[sweep] store a new path"
            ) from None
    outcomes = result.outcome_counts(model)
    report = {"store": store, "rows": len(result), "outcomes": outcomes}
    report["statuses"] = result.counts()
    if plot_path is not None:
        figure = sweep_map(result, args.plot_field, model=model, title=str(args.config.name))
        write_figure(figure, plot_path)
    print(json.dumps(report))
    return 0


def _fit(args) -> int:
    import numpy as np

    from .._analysis import kepler
    from .._fit.orbit_fits import fit_to_orbit
    from .._fit.trajectory_fit import fit_trajectory
    from .._plot import figures as plot
    from . import config as _config

    plot_path = check_output("--plot", args.plot) if args.plot else None
    save_path = check_save(args.save) if args.save else None
    config = _config.load(args.config)
    model, y0 = _config.model_and_state(config)
    settings = dict(config.get("fit", {}))
    kind = settings.pop("kind", "orbit")
    options = {k: settings[k] for k in ("params", "fit_y0", "steps", "method") if k in settings}
    t_obs = xy_obs = target = None
    with _user_values(str(args.config)):
        if kind == "orbit":
            if "target" not in settings:
                raise ConfigError(f"{args.config}: an orbit fit needs [fit.target]")
            target = kepler.KeplerOrbit(**settings["target"])
            result = fit_to_orbit(model, y0, target, progress=not args.no_progress, **options)
        else:
            if "data" not in settings:
                raise ConfigError(f"{args.config}: a trajectory fit needs fit.data")
            data = _config.load_observations(config, settings["data"])
            t_obs, xy_obs = data[:, 0], data[:, 1:]
            result = fit_trajectory(
                model, y0, t_obs, xy_obs, progress=not args.no_progress, **options
            )
    if plot_path is not None:
        figure = plot.fit_diagnostics(result, t_obs, xy_obs, args.config.name, target=target)
        write_figure(figure, plot_path)
    if save_path is not None:
        from .._persist.archive import save

        save(result, save_path)
    report = {
        "converged": result.converged,
        "verdict": result.verdict.name,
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
    from importlib.metadata import version

    parser = _Parser(
        prog="spherejax",
        description="Simulate, sweep and fit a sphere rolling without slipping on a surface.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"spherejax {version('spherejax')}")
    commands = parser.add_subparsers(dest="command", required=True)
    rep = commands.add_parser("reproduce", help="every case and orbit of the paper, audited")
    rep.add_argument("--out", default="figures", help="folder for PNGs and summary.md")
    rep.add_argument("--t-scale", type=_positive, default=1.0, help="fraction of each duration")
    rep.add_argument("--num-points", type=_samples, default=None, help="samples per run")
    rep.set_defaults(run=_reproduce)

    sim = commands.add_parser("simulate", help="one run from a config file or a paper case")
    sim.add_argument("config", nargs="?", type=pathlib.Path, default=None)
    sim.add_argument("--case", help="a special case: 1-7 or 1a")
    sim.add_argument("--model", help="a model or fit saved by sj.save or fit --save")
    sim.add_argument("--y0", type=numbers, help="with --model: the start, in state_names' order")
    sim.add_argument("--friction", action="store_true", help="with the paper's air drag")
    sim.add_argument("--t1", type=_positive, default=None, help="duration in s")
    sim.add_argument("--num-points", type=_samples, default=None, help="samples (default 4001)")
    sim.add_argument("--plot", help="write the x-y orbit to this image (.png, .pdf, .svg)")
    sim.add_argument("--animate", help="write an animation (.gif, or .mp4 with ffmpeg)")
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")
    sim.add_argument("--out", help="write every sampled quantity as .csv, .npz or .nc")
    sim.set_defaults(run=_simulate)

    swp = commands.add_parser("sweep", help="a sweep described by a config file")
    swp.add_argument("config", type=pathlib.Path)
    swp.add_argument("--plot", help="write a map of the sweep over its axes to this image")
    swp.add_argument(
        "--plot-field", metavar="NAME", default=None,
        help="colour the map by this summary (rho_max, t_end, energy_drift, num_steps, ...) "
        "instead of each row's outcome",
    )  # fmt: skip
    swp.add_argument("--no-progress", action="store_true")
    swp.add_argument(
        "--scheduler", metavar="ADDRESS",
        help="run the chunks on this Dask scheduler's workers (e.g. tcp://host:8786)",
    )  # fmt: skip
    swp.set_defaults(run=_sweep)

    fit = commands.add_parser("fit", help="a fit described by a config file")
    fit.add_argument("config", type=pathlib.Path)
    fit.add_argument("--plot", help="write a diagnostic figure to this image")
    fit.add_argument("--save", help="write the FitResult to this file (sj.load reads it)")
    fit.add_argument("--no-progress", action="store_true")
    fit.set_defaults(run=_fit)
    return parser


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"spherejax: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    from .._caching import process as runtime

    args = build_parser().parse_args(argv)
    runtime.start()
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning
            return args.run(args)
    except ConfigError as error:
        print(f"spherejax: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

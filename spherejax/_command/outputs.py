"""Files the command writes: sampled trajectories (.csv, .npz, .nc) and figures.

Every output path is resolved and checked (its format and its folder) before anything is
computed, so a typo costs a one-line error, not a finished solve.
"""

import pathlib
import shutil

from .config import ConfigError

SAMPLE_FORMATS = (".csv", ".npz", ".nc")
ANIMATION_FORMATS = (".gif", ".mp4")


def _figure_formats() -> tuple[str, ...]:
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(f".{name}" for name in FigureCanvasBase.get_supported_filetypes())


def check_output(flag: str, path: str) -> pathlib.Path:
    """The resolved path for an output option, or a ConfigError saying what is allowed."""
    resolved = pathlib.Path(path).expanduser().resolve()
    allowed = {"--out": SAMPLE_FORMATS, "--animate": ANIMATION_FORMATS}.get(flag)
    allowed = allowed or _figure_formats()
    suffix = resolved.suffix.lower()
    if suffix not in allowed:
        raise ConfigError(f"{flag} {path}: the file must end in one of {', '.join(allowed)}")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ConfigError(f"{flag} {path}: MP4 needs ffmpeg on the PATH; write a .gif instead")
    if not resolved.parent.is_dir():
        raise ConfigError(f"{flag} {path}: the folder {resolved.parent} does not exist")
    if resolved.is_dir():
        raise ConfigError(f"{flag} {path}: is a folder, not a file")
    return resolved


def write_figure(figure, path: pathlib.Path) -> None:
    """Save a figure at print resolution."""
    figure.savefig(path, dpi=150, bbox_inches="tight")


def write_samples(traj, path: pathlib.Path) -> None:
    """Write `t` and every sampled quantity of a trajectory (`Trajectory.OBSERVABLES`).

    - `.csv`: a plain header of names (pandas reads it as is) and one row per sample.
    - `.npz`: one array per name, plus `status`, `t_end` and `num_steps`.
    - `.nc`: netCDF through `Trajectory.to_xarray`, with units and the model's parameters.

    Each file is written beside `path` under a temporary name and renamed into place when it is
    complete, so a failure leaves no partial file.
    """
    partial = path.with_name(f".{path.name}.partial{path.suffix}")
    try:
        _write(traj, partial)
        partial.replace(path)
    finally:
        partial.unlink(missing_ok=True)


def _write(traj, path: pathlib.Path) -> None:
    import numpy as np

    if path.suffix == ".nc":
        traj.to_xarray().to_netcdf(path)
        return
    columns = traj.observables()
    if path.suffix == ".npz":
        extra = {"status": int(traj.status), "t_end": float(traj.t_end)}
        np.savez(path, **columns, **extra, num_steps=int(traj.num_steps))
        return
    table = np.column_stack(list(columns.values()))
    np.savetxt(path, table, delimiter=",", header=",".join(columns), comments="")

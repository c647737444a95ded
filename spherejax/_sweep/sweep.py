"""sweep(): many solves in chunks, sharded over every JAX device, persisted to zarr, resumable.

Each chunk is one compiled solve whose rows are split over a mesh of all devices (every core of
a CPU set up with `--xla_force_host_platform_device_count`, all GPUs, or all hosts after
`jax.distributed.initialize`); each device runs its own loop over its rows (`jax.shard_map`),
keeping its lanes full by refilling them as rows end (`lanes.solve_lanes`). A chunk's summaries
are written to the store as whole zarr chunks and only then marked done, so a sweep killed at any
moment resumes by recomputing exactly the chunks not yet marked.
"""

import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import equinox as eqx
import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from tqdm.auto import tqdm

from .._caching.fingerprint import fingerprint
from .._core.status import Status
from .._core.types import STATE_NAMES, ArrayLike
from .._models.abstract import AbstractModel
from .._models.params import check_parameters, get_parameter
from .._models.stops import Event
from .._solve.kernel import DEFAULT_MAX_STEPS
from .axes import field_units, swept_axes
from .chunks import padded_rows, run_chunk, solve_arguments
from .dask_engine import run_on_cluster
from .result import SweepResult
from .store import SweepStore

FORMAT_VERSION = 4
"""Bumped whenever the stored fields or their meaning change, so that old stores are refused."""


def sweep_grid(
    y0: ArrayLike, axes: Mapping[str, ArrayLike], *, model: AbstractModel | None = None
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The Cartesian product of value axes, as inputs for `sweep`.

    **Arguments:**
    - `y0`: the base state.
    - `axes`: name -> 1-D values; a name is a state component ("rho", "rhodot", "phi",
      "phidot" of a `RollingSphere`) or a scalar model parameter path ("surface.a", "k", ...).
      The first axis varies slowest (`numpy.meshgrid(..., indexing="ij")`), so results reshape
      to the axes' lengths.
    - `model`: the model whose `state_names` name the state components; None for a
      `RollingSphere` (then any other name must be a parameter path).

    **Returns:** `(y0s, params)`: the (N, d) initial states and the per-row parameter values.
    Raises ValueError for a name that is another model's state component without `model=`.
    """
    names = STATE_NAMES if model is None else model.state_names
    if model is None:
        _check_polar_names(axes)
    base = np.asarray(y0, dtype=float)
    if base.shape != (len(names),):
        raise ValueError(f"y0 must have shape ({len(names)},), got {base.shape}.")
    values = [np.asarray(v, dtype=float).ravel() for v in axes.values()]
    columns = [c.ravel() for c in np.meshgrid(*values, indexing="ij")] if values else []
    size = columns[0].size if columns else 1
    y0s, params = np.tile(base, (size, 1)), {}
    for name, column in zip(axes, columns, strict=True):
        if name in names:
            y0s[:, names.index(name)] = column
        else:
            params[name] = column
    return y0s, params


OTHER_STATE_NAMES = ("x", "xdot", "y", "ydot", "spin", "surface_angle")
"""State components of models other than the rubber `RollingSphere` (a RollingBall's, the
marble's spin, a turning surface's angle): `sweep_grid` needs their `model=`."""


def _check_polar_names(axes: Mapping[str, ArrayLike]) -> None:
    for name in axes:
        if name in OTHER_STATE_NAMES:
            raise ValueError(
                f"sweep_grid: {name!r} is not a state component of the rubber RollingSphere "
                f"({', '.join(STATE_NAMES)}); pass model= to name the state of another model."
            )


def _check_inputs(model, y0s, params) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    if not isinstance(model, AbstractModel):
        raise ValueError(
            f"sweep needs a model such as sj.RollingSphere, got {type(model).__name__}."
        )
    y0s = np.asarray(y0s, dtype=float)
    dim = len(model.state_names)
    if y0s.ndim != 2 or y0s.shape[1] != dim or y0s.shape[0] == 0:
        raise ValueError(f"y0s must have shape (N, {dim}) with N >= 1, got {y0s.shape}.")
    checked = {}
    for path, values in dict(params or {}).items():
        values = np.asarray(values, dtype=float)
        expected = (y0s.shape[0], *np.shape(get_parameter(model, path)))
        if values.shape != expected:
            raise ValueError(
                f"params[{path!r}] must have shape {expected} (one value per row of y0s), got "
                f"{values.shape}."
            )
        checked[path] = values
    check_parameters(model, checked)
    return y0s, checked


def sweep(
    model: AbstractModel,
    y0s: ArrayLike,
    t1: float,
    *,
    params: Mapping[str, ArrayLike] | None = None,
    t0: float = 0.0,
    store: str | None = None,
    chunk_size: int = 1024,
    resume: bool = True,
    progress: bool = True,
    trajectories: bool = False,
    num_points: int = 201,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = DEFAULT_MAX_STEPS,
    events: Sequence[Event] = (),
    lazy: bool = False,
    client=None,
) -> SweepResult:
    """Solve many initial states (and model parameters) and summarise each trajectory.

    **Arguments:**
    - `model`: an `AbstractModel`; `params` maps parameter paths ("surface.a", "k",
      "drag.coeffs", "surface.z", ...) to one value per row of `y0s` (see `sweep_grid`).
    - `y0s`: (N, d) initial states in the order of `model.state_names`; `t0`, `t1`: the span.
    - `store`: a directory for a zarr store, written chunk by chunk; None keeps all in memory.
    - `chunk_size`: rows per compiled solve (bounds memory; a sweep of fewer rows solves only
      its own); the store's chunking along rows.
    - `resume`: continue a store that holds this sweep (an error if it holds another);
      False overwrites it.
    - `progress`: a tqdm progress bar (rate and ETA) when standard error is a terminal.
    - `trajectories`: also keep the samples (N, num_points, d), d = len(model.state_names);
      for small sweeps.
    - `num_points`: samples per trajectory; the model's summaries (rho_min, rho_max, z_min and
      the energy change) are taken over them and the end state. `rtol`, `atol`, `max_steps`,
      `events` (functions (t, y, model) whose down-crossing of zero stops a row with status
      EVENT, such as leaving a region): as in `simulate`.
    - `lazy`: with a `store`, return its fields as zarr arrays read on demand
      (`SweepResult.load(store, lazy=True)`), so that memory stays flat for millions of rows.
    - `client`: a `dask.distributed.Client`: the chunks become tasks of its cluster, each worker
      writing its own rows into the `store` (needed); a chunk lost with its worker is run again.

    **Returns:** a `SweepResult`. Rows of invalid input get INVALID_INPUT; invalid parameter
    values raise ValueError before any solve.
    """
    y0s, params = _check_inputs(model, y0s, params)
    events = tuple(events)
    _check_options(events, chunk_size, num_points, t0, t1, store, lazy, client)
    settings = dict(
        t0=float(t0), t1=float(t1), rtol=rtol, atol=atol, max_steps=int(max_steps),
        num_points=int(num_points), chunk_size=int(chunk_size), trajectories=bool(trajectories),
        format=FORMAT_VERSION,
    )  # fmt: skip
    solve_args = solve_arguments(settings, events)
    ts = np.asarray(solve_args[0])
    writer = None
    if store is not None:
        manifest = _manifest(model, y0s, params, settings, events)
        writer = _open_store(store, manifest, y0s, params, ts, resume)
    elif jax.process_count() > 1:
        raise ValueError("a sweep over several processes needs a store to gather its rows in.")
    size, chunk = len(y0s), int(chunk_size)
    done = writer.done() if writer else np.zeros(math.ceil(size / chunk), bool)
    # Each process takes every processes-th pending chunk and splits it over its own devices,
    # so hosts never wait on each other inside a solve.
    mine = np.flatnonzero(~done)[jax.process_index() :: jax.process_count()]
    chunks = [(int(i), slice(i * chunk, min(size, (i + 1) * chunk))) for i in mine]
    with _progress_bar(chunks, progress) as bar:
        if client is not None:
            path = Path(store).resolve()
            run_on_cluster(client, path, model, y0s, params, settings, events, chunks, bar)
            fields = None
        else:
            fields = _run_here(model, y0s, params, solve_args, chunks, chunk, writer, bar)
    if jax.process_count() > 1:
        multihost_utils.sync_global_devices("spherejax sweep written")
    if writer is not None:
        return SweepResult.load(store, lazy=lazy)
    return _in_memory_result(model, y0s, params, fields, ts if trajectories else None)


def _check_options(events, chunk_size, num_points, t0, t1, store, lazy, client) -> None:
    if not all(callable(event) for event in events):
        raise ValueError("events must be functions (t, y, model) -> scalar.")
    if int(chunk_size) < 1 or int(num_points) < 2 or not (np.isfinite(t1 - t0) and t1 > t0):
        raise ValueError("sweep needs chunk_size >= 1, num_points >= 2 and finite t1 > t0.")
    if lazy and store is None:
        raise ValueError("lazy=True reads the result from its store: give a store.")
    if client is not None and (store is None or jax.process_count() > 1):
        raise ValueError(
            "a sweep on a Dask cluster needs a store (its workers write their rows there) and "
            "one controlling process, not jax.distributed."
        )


def _manifest(model, y0s, params, settings, events) -> dict:
    """What a store records of its sweep, with the hash of every input that a resumed sweep
    must share."""
    manifest = dict(settings, size=len(y0s), params=sorted(params), model=eqx.tree_pformat(model))
    manifest |= _described(model)
    manifest |= fingerprint(model, y0s, params, settings, events=events)
    return manifest


def _described(model) -> dict:
    """The names and units of a sweep's state, summaries and parameters."""
    names = list(model.state_names)
    units = [model.observables[name][0] for name in names]
    return dict(
        state_names=names, state_units=units, summaries=model.summary_units(),
        parameter_units=model.parameter_units(),
    )  # fmt: skip


def _open_store(store, manifest, y0s, params, ts, resume) -> SweepStore:
    """The store, opened (created, or checked against `manifest` to resume) by process 0 and
    then by the others."""
    writer = None
    if jax.process_index() == 0:
        writer = SweepStore.open(store, manifest, y0s, params, ts, resume=resume)
    if jax.process_count() > 1:
        multihost_utils.sync_global_devices("spherejax sweep store ready")
    if writer is None:
        writer = SweepStore.open(store, manifest, y0s, params, ts, resume=True)
    return writer


def _progress_bar(chunks, progress: bool) -> tqdm:
    """A progress bar over the rows of `chunks`, on process 0's terminal only."""
    processes, rank = jax.process_count(), jax.process_index()
    return tqdm(
        total=sum(rows.stop - rows.start for _, rows in chunks), unit="traj",
        dynamic_ncols=True,
        desc="sweep" if processes == 1 else f"sweep (process {rank} of {processes})",
        disable=not (progress and rank == 0 and sys.stderr.isatty()),
    )  # fmt: skip


def _run_here(model, y0s, params, solve_args, chunks, chunk, writer, bar) -> dict | None:
    """Solve `chunks` on this process's devices, each padded to the rows of a whole `chunk`
    (one compiled solve, whichever chunks are pending), into the store's `writer` or, without
    one, into fields in memory (returned)."""
    devices = np.array(jax.local_devices())
    sharding = NamedSharding(Mesh(devices, ("batch",)), PartitionSpec("batch"))
    size, trajectories = len(y0s), solve_args[4]
    padded = padded_rows(size, chunk, devices.size)
    fields = None if writer else _empty_fields(model, size, np.asarray(solve_args[0]), trajectories)
    for i, rows in chunks:
        out = run_chunk(model, y0s, params, rows, padded, sharding, solve_args)
        if writer is None:
            for name, value in out.items():
                fields[name][rows] = value
        else:
            writer.write(i, rows, out)
        bar.update(rows.stop - rows.start)
    return fields


def _in_memory_result(model, y0s, params, fields: dict, t) -> SweepResult:
    ys = fields.pop("ys", None)
    base = {name: fields.pop(name) for name in ("status", "t_end", "final", "num_steps")}
    axes = swept_axes(y0s, params, model.state_names)
    return SweepResult(
        y0=y0s, params=params, **base, summaries=fields, t=t, ys=ys, axes=axes,
        units=field_units(axes, _described(model)),
    )  # fmt: skip


def _empty_fields(model, size: int, ts: np.ndarray, trajectories: bool) -> dict[str, np.ndarray]:
    dim = len(model.state_names)
    fields = {
        "status": np.full(size, Status.INVALID_INPUT, np.int8),
        "num_steps": np.zeros(size, np.int64),
        "final": np.full((size, dim), np.nan),
        "t_end": np.full(size, np.nan),
    }
    fields |= {name: np.full(size, np.nan) for name in model.summary_units()}
    if trajectories:
        fields["ys"] = np.full((size, ts.size, dim), np.nan)
    return fields

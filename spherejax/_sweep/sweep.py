"""sweep(): many solves in chunks, sharded over every JAX device, persisted to zarr, resumable.

Each chunk is one compiled solve whose rows are split over a mesh of all devices (every core of
a CPU set up with `--xla_force_host_platform_device_count`, all GPUs, or all hosts after
`jax.distributed.initialize`); each device runs its own loop over its rows (`jax.shard_map`),
keeping its lanes full by refilling them as rows end (`_lanes.solve_lanes`). A chunk's summaries
are written to the store as whole zarr chunks and only then marked done, so a sweep killed at any
moment resumes by recomputing exactly the chunks not yet marked.
"""

import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from tqdm.auto import tqdm

from .._caching.fingerprint import fingerprint
from .._caching.trace_cache import persistent_jit
from .._core.status import Status
from .._core.types import STATE_NAMES, ArrayLike
from .._models.abstract import AbstractModel
from .._models.params import check_parameters, get_parameter, with_parameters
from .._models.stops import Event
from .._solve.kernel import DEFAULT_MAX_STEPS, SolveOptions, initial_statuses, with_initial_statuses
from .._solve.lanes import solve_lanes
from .store import SweepResult, SweepStore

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
      `RollingSphere`.

    **Returns:** `(y0s, params)`: the (N, d) initial states and the per-row parameter values.
    """
    names = STATE_NAMES if model is None else model.state_names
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


LANES = 64
"""Lanes per device (`_lanes.solve_lanes`): the rows each device advances at once."""


def _summarised_rows(model, params, y0s, ts, t0, t1, options, trajectories, events):
    """The summaries of some rows (the model's own, `AbstractModel.summaries`, after status,
    t_end, final and num_steps), and their samples as "ys" only when `trajectories`."""
    initial, index = initial_statuses(model, params, y0s)
    starts = initial == Status.SUCCESS
    lanes = min(LANES, y0s.shape[0])
    solved = solve_lanes(model, params, y0s, starts, ts, t0, t1, options, events, lanes)
    samples, status, t_end, steps, y_end, _ = with_initial_statuses(
        solved, initial, index, y0s, ts, t0
    )

    def summarise(p, y0, states, end):
        m = with_parameters(model, p).prepared()
        return m.summaries(y0, jnp.concatenate([states, end[None]]))

    out = {
        "status": status.astype(jnp.int8),
        "t_end": t_end,
        "final": y_end,
        "num_steps": steps.astype(jnp.int64),
    }
    out |= jax.vmap(summarise)(params, y0s, samples, y_end)
    return dict(out, ys=samples) if trajectories else out


@persistent_jit
def _sweep_chunk(model, params, y0s, ts, t0, t1, options, trajectories, events, mesh):
    """`_summarised_rows` of one chunk, each device solving its own rows in its own loop
    (`jax.shard_map`), so that no device waits on another's slowest row."""
    shared, static = eqx.partition((model, ts, t0, t1, options), eqx.is_array)

    def on_device(shared, params, y0s):
        model, ts, t0, t1, options = eqx.combine(shared, static)
        return _summarised_rows(model, params, y0s, ts, t0, t1, options, trajectories, events)

    batch = PartitionSpec("batch")
    return jax.shard_map(
        on_device, mesh=mesh, in_specs=(PartitionSpec(), batch, batch), out_specs=batch,
        check_vma=False,
    )(shared, params, y0s)  # fmt: skip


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


def solve_arguments(settings: dict, events: tuple[Event, ...]) -> tuple:
    """The solve arguments of `_sweep_chunk` after the rows: from a sweep's settings (t0, t1,
    num_points, rtol, atol, max_steps, trajectories) and its events."""
    t0, t1 = settings["t0"], settings["t1"]
    ts = np.linspace(t0, t1, settings["num_points"])
    options = SolveOptions(settings["rtol"], settings["atol"], settings["max_steps"])
    trajectories = settings["trajectories"]
    return (
        jnp.asarray(ts),
        jnp.asarray(t0, float),
        jnp.asarray(t1, float),
        options,
        trajectories,
        events,
    )


def padded_rows(size: int, chunk: int, devices: int) -> int:
    """The rows a chunk is compiled for: `chunk`, never more than the sweep's `size` (a small
    sweep costs its rows), rounded up to a multiple of the devices."""
    return math.ceil(min(chunk, size) / devices) * devices


def run_chunk(model, y0s, params, rows, padded, sharding, solve_args) -> dict[str, np.ndarray]:
    """Solve rows of the sweep, padded to `padded` rows (copies of the first) for one compile."""
    count = rows.stop - rows.start
    index = np.r_[np.arange(rows.start, rows.stop), np.full(padded - count, rows.start)]
    inputs = jax.device_put([y0s[index], {path: v[index] for path, v in params.items()}], sharding)
    out = _sweep_chunk(model, inputs[1], inputs[0], *solve_args, sharding.mesh)
    return {name: np.asarray(value)[:count] for name, value in out.items()}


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
    - `trajectories`: also keep the samples (N, num_points, 4); for small sweeps.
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
    settings = dict(
        t0=float(t0), t1=float(t1), rtol=rtol, atol=atol, max_steps=int(max_steps),
        num_points=int(num_points), chunk_size=int(chunk_size), trajectories=bool(trajectories),
        format=FORMAT_VERSION,
    )  # fmt: skip
    solve_args = solve_arguments(settings, events)
    ts = np.asarray(solve_args[0])
    size, chunk = len(y0s), int(chunk_size)
    processes, rank = jax.process_count(), jax.process_index()
    writer = None
    if store is not None:
        manifest = dict(settings, size=size, params=sorted(params), model=eqx.tree_pformat(model))
        names = list(model.state_names)
        units = [model.observables[name][0] for name in names]
        manifest |= dict(state_names=names, state_units=units, summaries=model.summary_units())
        manifest |= fingerprint(model, y0s, params, settings, events=events)
        if rank == 0:
            writer = SweepStore.open(store, manifest, y0s, params, ts, resume=resume)
        if processes > 1:
            multihost_utils.sync_global_devices("spherejax sweep store ready")
        if rank > 0:
            writer = SweepStore.open(store, manifest, y0s, params, ts, resume=True)
    elif processes > 1:
        raise ValueError("a sweep over several processes needs a store to gather its rows in.")
    done = writer.done() if writer else np.zeros(math.ceil(size / chunk), bool)
    fields = {} if writer else _empty_fields(model, size, ts, trajectories)
    # Each process takes every processes-th pending chunk and splits it over its own devices,
    # so hosts never wait on each other inside a solve.
    mine = np.flatnonzero(~done)[rank::processes]

    devices = np.array(jax.local_devices())
    sharding = NamedSharding(Mesh(devices, ("batch",)), PartitionSpec("batch"))
    padded = padded_rows(size, chunk, devices.size)
    row_counts = [min(size, (i + 1) * chunk) - i * chunk for i in range(done.size)]
    bar = tqdm(
        total=sum(row_counts[i] for i in mine), unit="traj", dynamic_ncols=True,
        desc="sweep" if processes == 1 else f"sweep (process {rank} of {processes})",
        disable=not (progress and rank == 0 and sys.stderr.isatty()),
    )  # fmt: skip
    chunks = [(int(i), slice(i * chunk, i * chunk + row_counts[i])) for i in mine]
    with bar:
        if client is not None:
            from .dask_engine import run_on_cluster

            path = Path(store).resolve()
            run_on_cluster(client, path, model, y0s, params, settings, events, chunks, bar)
        else:
            for i, rows in chunks:
                out = run_chunk(model, y0s, params, rows, padded, sharding, solve_args)
                if writer is None:
                    for name, value in out.items():
                        fields[name][rows] = value
                else:
                    writer.write(i, rows, out)
                bar.update(row_counts[i])
    if processes > 1:
        multihost_utils.sync_global_devices("spherejax sweep written")
    if writer is not None:
        return SweepResult.load(store, lazy=lazy)
    ys = fields.pop("ys", None)
    base = {name: fields.pop(name) for name in ("status", "t_end", "final", "num_steps")}
    t = ts if trajectories else None
    return SweepResult(y0=y0s, params=params, **base, summaries=fields, t=t, ys=ys)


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

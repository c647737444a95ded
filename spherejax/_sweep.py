"""sweep(): many solves in chunks, sharded over every JAX device, persisted to zarr, resumable.

Each chunk is one compiled batched solve whose batch axis is split over a mesh of all devices
(`jax.sharding`: every core of a CPU set up with `--xla_force_host_platform_device_count`, all
GPUs, or all hosts after `jax.distributed.initialize`). A chunk's summaries are written to the
store as whole zarr chunks and only then marked done, so a sweep killed at any moment resumes by
recomputing exactly the chunks not yet marked.
"""

import hashlib
import math
import re
import sys
from collections.abc import Mapping

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec
from tqdm.auto import tqdm

from ._integrate import DEFAULT_MAX_STEPS, _check_tolerances, _initial_statuses, _solve_batch
from ._model import RollingSphere
from ._params import check_parameters, get_parameter, with_parameters
from ._status import Status
from ._sweep_store import SweepResult, SweepStore
from ._trajectory import relative_energy_change
from ._types import STATE_NAMES, ArrayLike

FORMAT_VERSION = 3
"""Bumped whenever the stored fields or their meaning change, so that old stores are refused."""


def sweep_grid(
    y0: ArrayLike, axes: Mapping[str, ArrayLike]
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The Cartesian product of value axes, as inputs for `sweep`.

    **Arguments:**
    - `y0`: the base state (rho, rhodot, phi, phidot).
    - `axes`: name -> 1-D values; a name is a state component ("rho", "rhodot", "phi",
      "phidot") or a scalar model parameter path ("surface.a", "k", ...). The first axis varies
      slowest (`numpy.meshgrid(..., indexing="ij")`), so results reshape to the axes' lengths.

    **Returns:** `(y0s, params)`: the (N, 4) initial states and the per-row parameter values.
    """
    base = np.asarray(y0, dtype=float)
    if base.shape != (4,):
        raise ValueError(f"y0 must have shape (4,), got {base.shape}.")
    values = [np.asarray(v, dtype=float).ravel() for v in axes.values()]
    columns = [c.ravel() for c in np.meshgrid(*values, indexing="ij")] if values else []
    size = columns[0].size if columns else 1
    y0s, params = np.tile(base, (size, 1)), {}
    for name, column in zip(axes, columns, strict=True):
        if name in STATE_NAMES:
            y0s[:, STATE_NAMES.index(name)] = column
        else:
            params[name] = column
    return y0s, params


def _summarise(model, p, y0, samples, y_end):
    """rho_min, rho_max, z_min and the relative energy change over samples and end state."""
    m = with_parameters(model, p)
    states = jnp.concatenate([samples, y_end[None]])
    heights = jax.vmap(m.surface.height)(states[:, 0])
    drift = relative_energy_change(m, y0, states)
    return jnp.nanmin(states[:, 0]), jnp.nanmax(states[:, 0]), jnp.nanmin(heights), drift


@eqx.filter_jit
def _sweep_chunk(model, params, y0s, ts, t0, t1, rtol, atol, max_steps, trajectories):
    """The summaries of one chunk, and its samples as "ys" only when `trajectories`."""
    initial, index = _initial_statuses(model, params, y0s)
    samples, status, t_end, steps, y_end, _ = _solve_batch(
        model, params, y0s, initial, index, ts, t0, t1, rtol, atol, max_steps, (),
        diffrax.RecursiveCheckpointAdjoint(),
    )  # fmt: skip
    rho_min, rho_max, z_min, drift = jax.vmap(lambda *a: _summarise(model, *a))(
        params, y0s, samples, y_end
    )
    out = {
        "status": status.astype(jnp.int8),
        "t_end": t_end,
        "final": y_end,
        "rho_min": rho_min,
        "rho_max": rho_max,
        "z_min": z_min,
        "energy_drift": drift,
        "num_steps": steps.astype(jnp.int64),
    }
    return dict(out, ys=samples) if trajectories else out


def _fingerprint(model, y0s, params, settings) -> str:
    """A hash of every input that determines the result, so a store resumes only its own sweep."""
    digest = hashlib.sha256()
    leaves, treedef = jax.tree.flatten(model)
    # Static callables (a FunctionSurface) print with their address; the name is what is kept.
    digest.update(re.sub(r" at 0x[0-9a-fA-F]+", "", str(treedef)).encode())
    for array in (*leaves, y0s, *(params[path] for path in sorted(params))):
        digest.update(np.ascontiguousarray(np.asarray(array, dtype=float)).tobytes())
    digest.update(repr((sorted(params), settings)).encode())
    return digest.hexdigest()


def _check_inputs(model, y0s, params) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    if not isinstance(model, RollingSphere):
        raise ValueError(f"sweep needs a RollingSphere, got {type(model).__name__}.")
    y0s = np.asarray(y0s, dtype=float)
    if y0s.ndim != 2 or y0s.shape[1] != 4 or y0s.shape[0] == 0:
        raise ValueError(f"y0s must have shape (N, 4) with N >= 1, got {y0s.shape}.")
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


def _run_chunk(model, y0s, params, rows, padded, sharding, solve_args) -> dict[str, np.ndarray]:
    """Solve rows of the sweep, padded to `padded` rows (copies of the first) for one compile."""
    count = rows.stop - rows.start
    index = np.r_[np.arange(rows.start, rows.stop), np.full(padded - count, rows.start)]
    inputs = jax.device_put([y0s[index], {path: v[index] for path, v in params.items()}], sharding)
    out = _sweep_chunk(model, inputs[1], inputs[0], *solve_args)
    return {name: np.asarray(value)[:count] for name, value in out.items()}


def sweep(
    model: RollingSphere,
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
) -> SweepResult:
    """Solve many initial states (and model parameters) and summarise each trajectory.

    **Arguments:**
    - `model`: a `RollingSphere`; `params` maps parameter paths ("surface.a", "k",
      "drag.coeffs", ...) to one value per row of `y0s` (see `sweep_grid`).
    - `y0s`: (N, 4) initial states in the paper's order; `t0`, `t1`: the time span.
    - `store`: a directory for a zarr store, written chunk by chunk; None keeps all in memory.
    - `chunk_size`: rows per compiled solve (bounds memory); the store's chunking along rows.
    - `resume`: continue a store that holds this sweep (an error if it holds another);
      False overwrites it.
    - `progress`: a tqdm progress bar (rate and ETA) when standard error is a terminal.
    - `trajectories`: also keep the samples (N, num_points, 4); for small sweeps.
    - `num_points`: samples per trajectory; rho_min, rho_max, z_min and the energy change
      are taken over them and the end state. `rtol`, `atol`, `max_steps`: as in `simulate`.

    **Returns:** a `SweepResult`. Rows of invalid input get INVALID_INPUT; invalid parameter
    values raise ValueError before any solve.
    """
    y0s, params = _check_inputs(model, y0s, params)
    _check_tolerances(rtol, atol, jnp.float64 if jax.config.jax_enable_x64 else jnp.float32)
    if int(chunk_size) < 1 or int(num_points) < 2 or not (np.isfinite(t1 - t0) and t1 > t0):
        raise ValueError("sweep needs chunk_size >= 1, num_points >= 2 and finite t1 > t0.")
    ts = np.linspace(t0, t1, int(num_points))
    settings = dict(
        t0=float(t0), t1=float(t1), rtol=rtol, atol=atol, max_steps=int(max_steps),
        num_points=int(num_points), chunk_size=int(chunk_size), trajectories=bool(trajectories),
        format=FORMAT_VERSION,
    )  # fmt: skip
    size, chunk = len(y0s), int(chunk_size)
    processes, rank = jax.process_count(), jax.process_index()
    writer = None
    if store is not None:
        manifest = dict(settings, size=size, params=sorted(params), model=eqx.tree_pformat(model))
        manifest["inputs_sha256"] = _fingerprint(model, y0s, params, settings)
        if rank == 0:
            writer = SweepStore.open(store, manifest, y0s, params, ts, resume=resume)
        if processes > 1:
            multihost_utils.sync_global_devices("spherejax sweep store ready")
        if rank > 0:
            writer = SweepStore.open(store, manifest, y0s, params, ts, resume=True)
    elif processes > 1:
        raise ValueError("a sweep over several processes needs a store to gather its rows in.")
    done = writer.done() if writer else np.zeros(math.ceil(size / chunk), bool)
    fields = {} if writer else _empty_fields(size, ts, trajectories)
    # Each process takes every processes-th pending chunk and splits it over its own devices,
    # so hosts never wait on each other inside a solve.
    mine = np.flatnonzero(~done)[rank::processes]

    devices = np.array(jax.local_devices())
    sharding = NamedSharding(Mesh(devices, ("batch",)), PartitionSpec("batch"))
    padded = math.ceil(chunk / devices.size) * devices.size
    solve_args = (
        jnp.asarray(ts),
        jnp.asarray(t0, float),
        jnp.asarray(t1, float),
        jnp.asarray(rtol, float),
        jnp.asarray(atol, float),
        int(max_steps),
        bool(trajectories),
    )
    row_counts = [min(size, (i + 1) * chunk) - i * chunk for i in range(done.size)]
    bar = tqdm(
        total=sum(row_counts[i] for i in mine), unit="traj", dynamic_ncols=True,
        desc="sweep" if processes == 1 else f"sweep (process {rank} of {processes})",
        disable=not (progress and rank == 0 and sys.stderr.isatty()),
    )  # fmt: skip
    with bar:
        for i in (int(i) for i in mine):
            rows = slice(i * chunk, i * chunk + row_counts[i])
            out = _run_chunk(model, y0s, params, rows, padded, sharding, solve_args)
            if writer is None:
                for name, value in out.items():
                    fields[name][rows] = value
            else:
                writer.write(i, rows, out)
            bar.update(row_counts[i])
    if processes > 1:
        multihost_utils.sync_global_devices("spherejax sweep written")
    if writer is not None:
        return SweepResult.load(store)
    return SweepResult(y0=y0s, params=params, t=ts if trajectories else None, **fields)


def _empty_fields(size: int, ts: np.ndarray, trajectories: bool) -> dict[str, np.ndarray]:
    fields = {
        "status": np.full(size, Status.INVALID_INPUT, np.int8),
        "num_steps": np.zeros(size, np.int64),
        "final": np.full((size, 4), np.nan),
    }
    for name in ("t_end", "rho_min", "rho_max", "z_min", "energy_drift"):
        fields[name] = np.full(size, np.nan)
    fields["ys"] = np.full((size, ts.size, 4), np.nan) if trajectories else None
    return fields

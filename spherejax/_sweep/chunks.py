"""A sweep's chunks: each one compiled solve of its rows, split over a mesh of devices.

Each device runs its own loop over its rows (`jax.shard_map`), keeping its lanes full by
refilling them as rows end (`lanes.solve_lanes`), and summarises each row with the model's own
summaries. `sweep` runs the chunks in this process; `dask_engine` runs them as tasks of a
cluster, on the same compiled function.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import PartitionSpec

from .._caching.trace_cache import persistent_jit
from .._core.status import Status
from .._models.params import with_parameters
from .._models.stops import Event
from .._solve.batch import initial_statuses, solve_rows, with_initial_statuses
from .._solve.kernel import SolveOptions
from .._solve.lanes import solve_lanes

LANES = 64
"""Lanes per device (`lanes.solve_lanes`): the rows each device advances at once."""


def summarised_rows(model, params, y0s, ts, t0, t1, options, trajectories, events):
    """The summaries of some rows (the model's own, `AbstractModel.summaries`, after status,
    t_end, final and num_steps), and their samples as "ys" only when `trajectories`."""
    initial, index = initial_statuses(model, params, y0s)
    if model.event_capacity:  # contact modes: each row its own loop over segments
        solved = solve_rows(model, params, y0s, initial, index, ts, t0, t1, options, events)
    else:
        starts = initial == Status.SUCCESS
        lanes = min(LANES, y0s.shape[0])
        solved = solve_lanes(model, params, y0s, starts, ts, t0, t1, options, events, lanes)
        solved = with_initial_statuses(solved, initial, index, y0s, ts, t0)

    def summarise(p, y0, states, end):
        m = with_parameters(model, p).prepared()
        return m.summaries(y0, jnp.concatenate([states, end[None]]))

    out = {
        "status": solved.status.astype(jnp.int8),
        "t_end": solved.t_end,
        "final": solved.y_end,
        "num_steps": solved.num_steps.astype(jnp.int64),
    }
    out |= jax.vmap(summarise)(params, y0s, solved.samples, solved.y_end)
    if model.event_capacity:
        out |= jax.vmap(model.record_summaries)(solved.record)
    return dict(out, ys=solved.samples) if trajectories else out


@persistent_jit
def sweep_chunk(model, params, y0s, ts, t0, t1, options, trajectories, events, mesh):
    """`summarised_rows` of one chunk, each device solving its own rows in its own loop
    (`jax.shard_map`), so that no device waits on another's slowest row."""
    shared, static = eqx.partition((model, ts, t0, t1, options), eqx.is_array)

    def on_device(shared, params, y0s):
        model, ts, t0, t1, options = eqx.combine(shared, static)
        return summarised_rows(model, params, y0s, ts, t0, t1, options, trajectories, events)

    batch = PartitionSpec("batch")
    return jax.shard_map(
        on_device, mesh=mesh, in_specs=(PartitionSpec(), batch, batch), out_specs=batch,
        check_vma=False,
    )(shared, params, y0s)  # fmt: skip


def solve_arguments(settings: dict, events: tuple[Event, ...]) -> tuple:
    """The solve arguments of `sweep_chunk` after the rows: from a sweep's settings (t0, t1,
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
    out = sweep_chunk(model, inputs[1], inputs[0], *solve_args, sharding.mesh)
    return {name: np.asarray(value)[:count] for name, value in out.items()}

"""Batches of solves: each element's solve from its own start, and the statuses of those that
cannot start.

`solve_batch` is what `simulate` compiles: a vmapped solve of each element, in one go
(`solve_one`), or for a model with contact modes one segment per mode (`segments`).
"""

import diffrax
import jax
import jax.numpy as jnp

from .._caching.trace_cache import persistent_jit
from .._core.status import Status
from .._core.types import Array, Float, Scalar
from .._models.abstract import AbstractModel
from .._models.params import with_parameters
from .._models.stops import Event, initial_status
from .kernel import SolveOptions, SolveOutput, SolveSetup, solve_end
from .segments import solve_segments

BATCH_AXIS = "spherejax_batch"
"""The name of a batch's vmapped axis in `solve_rows` (a model with contact modes reads which
modes its elements are in across it)."""


def solve_one(
    model: AbstractModel,
    y0: Array,
    ts: Float[Array, " T"],
    t0: Scalar,
    t1: Scalar,
    options: SolveOptions,
    events: tuple[Event, ...],
    batch_axis: str | None = None,
):
    """One element's `SolveOutput` (a model with contact modes: `segments.solve_segments`),
    vmapped over `batch_axis` if it is named."""
    if model.event_capacity:
        return solve_segments(model, y0, ts, t0, t1, options, events, batch_axis)
    setup = SolveSetup(model, y0, t0, t1, options, events)
    saveat = diffrax.SaveAt(
        subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)], solver_state=True
    )
    sol = setup.solve(saveat, t0, setup.u0, options.max_steps)
    t_end, u_end = solve_end(sol)
    return setup.finish(ts, sol.result, t_end, u_end, sol.ys[0], sol.stats["num_steps"])


@persistent_jit
def initial_statuses(model, params, y0s):
    """Each element's status at t0; `params` maps paths to per-element values (see `sweep`)."""
    return jax.vmap(lambda p, y: initial_status(with_parameters(model, p), y))(params, y0s)


@persistent_jit
def solve_batch(model, params, y0s, initial, initial_index, ts, t0, t1, options, events):
    """`solve_rows` compiled (and kept) as one function: what `simulate` calls."""
    return solve_rows(model, params, y0s, initial, initial_index, ts, t0, t1, options, events)


def solve_rows(model, params, y0s, initial, initial_index, ts, t0, t1, options, events):
    """Solve each element that may start; the others keep their initial status, stopped at t0.

    With equinox's run-time checks off (`spherejax.runtime.start()`), a forward derivative
    (`jax.jvp`, `ForwardMode`) through an event's time holds no raising linear solve: no host
    callback, so JAX's persistent cache keeps it, and a grazing stop gives that element a
    non-finite tangent instead of failing the whole batch.

    Element i uses `model` with the parameters `params[path][i]` (none for `simulate`).
    Elements that cannot start are replaced by one that can for the solve, so that they cost no
    more than it and never perturb the others.
    """
    starts = initial == Status.SUCCESS
    first = jnp.argmax(starts)
    safe = jnp.where(starts[:, None], y0s, y0s[first])
    safe_params = jax.tree.map(
        lambda v: jnp.where(starts.reshape(-1, *(1,) * (v.ndim - 1)), v, v[first]), params
    )

    def solve(p, y):
        m = with_parameters(model, p)
        return solve_one(m, y, ts, t0, t1, options, events, BATCH_AXIS)

    return with_initial_statuses(
        jax.vmap(solve, axis_name=BATCH_AXIS)(safe_params, safe), initial, initial_index, y0s,
        ts, t0,
    )  # fmt: skip


def with_initial_statuses(solved: SolveOutput, initial, initial_index, y0s, ts, t0) -> SolveOutput:
    """A batch's outputs, `solved` where the element started and its initial status (stopped
    at t0) where it did not."""
    starts = initial == Status.SUCCESS
    # A stop at t0 keeps the sample at t0 (a lift-off there is physics); invalid input keeps none.
    kept = (ts <= t0)[None, :, None] & (initial != Status.INVALID_INPUT)[:, None, None]
    at_start = jnp.where(kept, y0s[:, None, :], jnp.nan)
    record = jax.tree.map(_unrecorded, solved.record)
    unstarted = SolveOutput(
        at_start, initial, jnp.broadcast_to(t0, starts.shape), jnp.zeros_like(solved.num_steps),
        y0s, initial_index, record,
    )  # fmt: skip
    return solved.where(starts, unstarted)


def _unrecorded(value: Array) -> Array:
    """A record's entry for an element that never started: NaN, or -1 for codes."""
    fill = jnp.nan if jnp.issubdtype(value.dtype, jnp.floating) else -1
    return jnp.full_like(value, fill)

"""A solve that goes on across transitions: one kernel solve per contact mode, mapped between.

A model with contact modes (`AbstractModel.event_capacity` > 0; `ContactBall`) starts in the mode
its state classifies (`model.start`). Each segment is a kernel solve (`SolveSetup`) of the
model's `segment` in that mode, ending at the first of its stops. A transition stop maps the
state on (`model.transition`) and starts the next segment at the event's time; any other stop,
t1, or the `event_capacity`-th recorded transition ends the solve. Each event time's derivative
comes from the root find's implicit function theorem, as for any stop.

The loop runs segments while any element of a batch goes on (`lax.while_loop`), at most
2 event_capacity + 2 of them; a segment after an element's end changes nothing. Under a batch
mapped with `batch_axis` (`batch.solve_rows`), each segment learns which modes the batch's live
elements are in (`lax.pmax`), so that it evaluates no other mode's equations. Reverse mode
cannot differentiate a while loop, so under diffrax's default adjoint the gradient comes from
the same loop written as a `lax.scan` of the most segments (`_loop`), and forward mode
(`diffrax.ForwardMode`) differentiates the while loop itself; any other adjoint uses the scan.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp

from .._core.modes import Mode
from .._core.status import Status
from .kernel import SolveOutput, SolveSetup, solve_end

IDLE_SPAN = 1e-9
"""A segment after the end solves over this fraction of t1 - t0 before t1, and is discarded."""


def _user_event(event):
    """A user event `event(t, y, model)` of the user's state, as a segment's condition."""

    def condition(t, u, segment):
        return event(t, segment.model.user_state(u, segment.mode), segment.model)

    return condition


def _record(size: int, points: int, dim: int, user_dim: int) -> dict:
    return {
        "packed": jnp.full((points, dim), jnp.nan),
        "mode": jnp.full(points, -1),
        "event_t": jnp.full(size, jnp.nan),
        "event_kind": jnp.full(size, -1),
        "event_mode": jnp.full(size, -1),
        "event_state": jnp.full((size, user_dim), jnp.nan),
    }


def solve_segments(model, y0, ts, t0, t1, options, events, batch_axis=None) -> SolveOutput:
    """One element's `SolveOutput` through its transitions; `record` holds each sample's `mode`
    and `energy_lost`, and the transitions' `event_t`, `event_kind`, `event_mode` (the mode
    after) and `event_state` (the state after), NaN and -1 past the last. `batch_axis` names
    the vmapped axis of the batch this element is in (None: the element alone)."""
    model = model.prepared()
    mode, u, anchor = model.start(y0)
    conditions = tuple(_user_event(event) for event in events)
    transitions = len(model.segment(mode, u, anchor).stops()) - len(model.stops())
    record = _record(model.event_capacity, ts.shape[0], u.shape[0], y0.shape[0])
    carry = dict(
        t=jnp.asarray(t0, float), u=u, mode=mode, anchor=anchor, record=record,
        count=jnp.asarray(0), steps=jnp.asarray(0), status=jnp.asarray(Status.MAX_EVENTS),
        stop_index=jnp.asarray(-1), done=jnp.asarray(False),
    )  # fmt: skip

    inputs = (model, ts, t0, t1, options, conditions, transitions, batch_axis)
    length = 2 * model.event_capacity + 2
    if isinstance(options.adjoint, diffrax.ForwardMode):
        carry = _while(inputs, carry, length)
    elif isinstance(options.adjoint, diffrax.RecursiveCheckpointAdjoint):
        carry = _loop((inputs, carry), length)
    else:
        carry = _scan(inputs, carry, length)
    return _output(model, carry)


def _segment(inputs, carry):
    """The loop's carry after one more segment (`_advanced`)."""
    model, ts, t0, t1, options, conditions, transitions, batch_axis = inputs
    live = ~carry["done"]
    start = jnp.where(live, carry["t"], t1 - IDLE_SPAN * (t1 - t0))
    present = _modes_present(carry["mode"], live, batch_axis)
    segment = model.segment(carry["mode"], carry["u"], carry["anchor"], present)
    setup = SolveSetup(segment, carry["u"], start, t1, options, conditions)
    clipped = jnp.clip(ts, start, t1)
    saveat = diffrax.SaveAt(
        subs=[diffrax.SubSaveAt(ts=clipped), diffrax.SubSaveAt(t1=True)], solver_state=True
    )
    sol = setup.solve(saveat, start, setup.u0, options.max_steps)
    t_end, u_end = solve_end(sol)
    out = setup.finish(clipped, sol.result, t_end, u_end, sol.ys[0], sol.stats["num_steps"])
    fired = (sol.result == diffrax.RESULTS.event_occurred) & (out.stop_index >= 0)
    fired = live & fired & (out.stop_index < transitions)
    after = model.transition(out.y_end, carry["mode"], carry["anchor"], out.stop_index)
    state_after = model.user_state(after[1], after[0])
    return _advanced(carry, live, fired, out, after, state_after, ts, transitions,
                     model.event_capacity)  # fmt: skip


def _modes_present(mode, live, batch_axis):
    """Whether some live element of the batch is in each mode (this element's alone without
    `batch_axis`); an element after its end needs none."""
    here = (live & (mode == jnp.arange(len(Mode)))).astype(jnp.int32)
    if batch_axis is not None:
        here = jax.lax.pmax(here, batch_axis)
    return here > 0


def _while(inputs, carry, length: int):
    """The segments while an element goes on, at most `length`."""

    def going_on(state):
        return (state[0] < length) & ~state[1]["done"]

    def step(state):
        return state[0] + 1, _segment(inputs, state[1])

    return jax.lax.while_loop(going_on, step, (jnp.asarray(0), carry))[1]


def _scan(inputs, carry, length: int):
    """`length` segments, reverse-differentiable (those after the end change nothing)."""
    return jax.lax.scan(lambda c, _: (_segment(inputs, c), None), carry, length=length)[0]


@eqx.filter_custom_vjp
def _loop(inputs_and_carry, length: int):
    """`_while`'s result, differentiated in reverse mode as `_scan`."""
    return _while(*inputs_and_carry, length)


def _unbatched(inputs_and_carry):
    """The loop's inputs without the batch's axis name: a custom_vjp's rules run outside the
    vmap that names it, so their segments evaluate every mode's equations."""
    inputs, carry = inputs_and_carry
    return (*inputs[:-1], None), carry


@_loop.def_fwd
def _loop_forward(perturbed, inputs_and_carry, length: int):
    del perturbed
    return eqx.filter_vjp(lambda both: _scan(*both, length), _unbatched(inputs_and_carry))


@_loop.def_bwd
def _loop_backward(pullback, cotangent, perturbed, inputs_and_carry, length: int):
    del perturbed
    shapes = eqx.filter_eval_shape(lambda both: _scan(*both, length), _unbatched(inputs_and_carry))

    def dense(grad, shape):  # the pullback wants zeros for unperturbed floats, None for others
        if not jnp.issubdtype(shape.dtype, jnp.inexact):
            return None
        return jnp.zeros(shape.shape, shape.dtype) if grad is None else grad

    cotangent = jax.tree.map(dense, cotangent, shapes, is_leaf=lambda x: x is None)
    return pullback(cotangent)[0]


def _advanced(carry, live, fired, out: SolveOutput, after, state_after, ts, transitions, size):
    """The loop's carry after one segment (`out`) and, where a transition `fired`, its map
    `after` = (mode, packed state, slip direction, recorded event or -1), with `state_after` its
    state in the user's coordinates; `transitions` stops come first, `size` events are kept."""
    mode_after, u_after, anchor_after, event = after
    record = dict(carry["record"])
    inside = live & (ts >= carry["t"]) & (ts <= out.t_end)
    record["packed"] = jnp.where(inside[:, None], out.samples, record["packed"])
    record["mode"] = jnp.where(inside, carry["mode"], record["mode"])
    recorded = fired & (event >= 0)
    slot = jnp.minimum(carry["count"], size - 1)
    entries = (("event_t", out.t_end), ("event_kind", event), ("event_mode", mode_after),
               ("event_state", state_after))  # fmt: skip
    for name, value in entries:
        record[name] = jnp.where(recorded, record[name].at[slot].set(value), record[name])
    count = carry["count"] + recorded
    exhausted = recorded & (count >= size)
    ends = live & (~fired | exhausted)
    final_index = jnp.where(out.stop_index >= transitions, out.stop_index - transitions, -1)
    return dict(
        t=jnp.where(live, out.t_end, carry["t"]),
        u=jnp.where(fired, u_after, jnp.where(live, out.y_end, carry["u"])),
        mode=jnp.where(fired, mode_after, carry["mode"]),
        anchor=jnp.where(fired, anchor_after, carry["anchor"]),
        record=record,
        count=count,
        steps=carry["steps"] + jnp.where(live, out.num_steps, 0),
        status=jnp.where(
            ends, jnp.where(exhausted, Status.MAX_EVENTS, out.status), carry["status"]
        ),
        stop_index=jnp.where(ends & ~exhausted, final_index, carry["stop_index"]),
        done=carry["done"] | ends,
    )


def _output(model, carry) -> SolveOutput:
    """The element's `SolveOutput`, its samples and end in the user's state."""
    record = carry["record"]
    sampled = record["mode"] >= 0

    def user(u, mode):
        return model.user_state(u, jnp.maximum(mode, 0))

    samples = jax.vmap(user)(jnp.nan_to_num(record["packed"]), record["mode"])
    samples = jnp.where(sampled[:, None], samples, jnp.nan)
    lost = jnp.where(sampled, jax.vmap(model.energy_lost)(record["packed"]), jnp.nan)
    kept = {name: value for name, value in record.items() if name != "packed"}
    y_end = model.user_state(carry["u"], carry["mode"])
    return SolveOutput(
        samples, carry["status"], carry["t"], carry["steps"], y_end, carry["stop_index"],
        dict(kept, energy_lost=lost),
    )  # fmt: skip

"""simulate(): integrate a RollingSphere with diffrax, with status codes, events and batching.

The solve runs on a dimensionless state (`RollingSphere.natural_scales`) with Dopri8, an 8th-order
adaptive Runge–Kutta method suited to tight tolerances, with diffrax's `throw=False`, a finite
`max_steps` and a `dtmin` that stops (rather than forces) a collapsing step, so that every solve
ends in bounded time with a status instead of an exception or a silent NaN.
"""

from collections.abc import Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._events import DOMAIN_EDGE_STOP, EDGE_TOLERANCE, Event, all_stops, initial_status
from ._model import RollingSphere, concrete_values
from ._params import with_parameters
from ._status import Status
from ._trajectory import Trajectory
from ._types import Array, ArrayLike, Float, Scalar, State
from ._watch import GuardedSolver, StopWatch

DEFAULT_MAX_STEPS = 1_000_000
DTMIN_FRACTION = 1e-13
"""dtmin as a fraction of t1 - t0: a step this small means the solution is no longer finite."""
EVENT_TIME_RTOL = 8
"""An event time is located to EVENT_TIME_RTOL machine epsilons of |t| and of t1 - t0."""


class SimulationError(RuntimeError):
    """Raised by `simulate(..., throw=True)` when an unbatched solve does not succeed."""


def stage_loop(adjoint: diffrax.AbstractAdjoint) -> str | None:
    """The Runge–Kutta stage loop that diffrax's `adjoint` would choose ("lax" for forward mode,
    "bounded" for recursive checkpointing), which it cannot set through `GuardedSolver`."""
    if isinstance(adjoint, diffrax.ForwardMode):
        return "lax"
    if isinstance(adjoint, diffrax.RecursiveCheckpointAdjoint):
        return "bounded"
    return None


def _status_from_result(result: diffrax.RESULTS, stop_status: Array) -> Array:
    """Map diffrax's result to an `sj.Status` code; `stop_status` is the status of the stop that
    fired, used where an event ended the solve.

    A collapsed step (dtmin) and a non-finite state are NONFINITE; a failure of the event's
    root finder (a result optimistix reports) is EVENT_NOT_LOCATED.
    """
    results = diffrax.RESULTS
    status = jnp.where(result == results.successful, Status.SUCCESS, Status.EVENT_NOT_LOCATED)
    for failure in (results.dt_min_reached, results.nonfinite, results.internal_error):
        status = jnp.where(result == failure, Status.NONFINITE, status)
    status = jnp.where(result == results.max_steps_reached, Status.MAX_STEPS, status)
    return jnp.where(result == results.event_occurred, stop_status, status)


def _solve_one(
    model: RollingSphere,
    y0: State,
    ts: Float[Array, " T"],
    t0: Scalar,
    t1: Scalar,
    rtol: float,
    atol: float,
    max_steps: int,
    events: tuple[Event, ...],
    adjoint: diffrax.AbstractAdjoint,
):
    scales = model.natural_scales(y0)
    stops = all_stops(model, events)
    watch = StopWatch(model, scales, t0, y0 / scales, stops)

    def field(t, u, args):
        return model.vector_field(t, u * scales) / scales

    controller = diffrax.PIDController(
        rtol=rtol, atol=atol, dtmin=DTMIN_FRACTION * (t1 - t0), force_dtmin=False
    )
    saveat = diffrax.SaveAt(
        subs=[diffrax.SubSaveAt(ts=ts), diffrax.SubSaveAt(t1=True)], solver_state=True
    )
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        GuardedSolver(diffrax.Dopri8(scan_kind=stage_loop(adjoint))),
        t0,
        t1,
        dt0=None,
        y0=y0 / scales,
        args=watch,
        saveat=saveat,
        stepsize_controller=controller,
        max_steps=max_steps,
        throw=False,
        event=watch.event(EVENT_TIME_RTOL * float(jnp.finfo(y0.dtype).eps), t1 - t0),
        adjoint=adjoint,
    )
    # An event's time and state come from its root find, any other end from the last accepted
    # step (see GuardedSolver).
    stopped = sol.result == diffrax.RESULTS.event_occurred
    _, t_accepted, u_accepted = sol.solver_state
    t_end = jnp.where(stopped, sol.ts[1][0], t_accepted)
    u_end = jnp.where(stopped, sol.ys[1][0], u_accepted)
    stop_index = jnp.where(stopped, watch.which(t_end, u_end), -1)
    status = _status_from_result(sol.result, jnp.asarray([s.status for s in stops])[stop_index])
    # Overflowing inputs can make diffrax's first step, and so its time, NaN: nothing was reached.
    finite_time = jnp.isfinite(t_end)
    t_end = jnp.where(finite_time, t_end, t0)
    y_end = u_end * scales
    reached = ts <= t_end
    samples = jnp.where(reached[:, None], sol.ys[0] * scales, jnp.nan)
    # diffrax leaves a sample at t0 unwritten (inf) when no step is ever accepted.
    samples = jnp.where((ts == t0)[:, None], y0, samples)
    finite = jnp.all(jnp.isfinite(samples) | ~reached[:, None]) & jnp.all(jnp.isfinite(y_end))
    finite = finite & finite_time
    status = jnp.where(finite, status, Status.NONFINITE)
    margin = jnp.abs(model.surface.domain_margin(y_end[0]))
    at_edge = (status == Status.NONFINITE) & finite & (margin <= EDGE_TOLERANCE * scales[0])
    status = jnp.where(at_edge, Status.SINGULAR, status)
    stop_index = jnp.where(at_edge, stops.index(DOMAIN_EDGE_STOP), stop_index)
    return samples, status, t_end, sol.stats["num_steps"], y_end, stop_index


@eqx.filter_jit
def _initial_statuses(model, params, y0s):
    """Each element's status at t0; `params` maps paths to per-element values (see `sweep`)."""
    return jax.vmap(lambda p, y: initial_status(with_parameters(model, p), y))(params, y0s)


@eqx.filter_jit
def _solve_batch(
    model, params, y0s, initial, initial_index, ts, t0, t1, rtol, atol, max_steps, events, adjoint
):
    """Solve each element that may start; the others keep their initial status, stopped at t0.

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
        return _solve_one(m, y, ts, t0, t1, rtol, atol, max_steps, events, adjoint)

    samples, status, t_end, steps, y_end, stop_index = jax.vmap(solve)(safe_params, safe)
    # A stop at t0 keeps the sample at t0 (a lift-off there is physics); invalid input keeps none.
    kept = (ts <= t0)[None, :, None] & (initial != Status.INVALID_INPUT)[:, None, None]
    at_start = jnp.where(kept, y0s[:, None, :], jnp.nan)
    return (
        jnp.where(starts[:, None, None], samples, at_start),
        jnp.where(starts, status, initial),
        jnp.where(starts, t_end, t0),
        jnp.where(starts, steps, 0),
        jnp.where(starts[:, None], y_end, y0s),
        jnp.where(starts, stop_index, initial_index),
    )


def _check_tolerances(rtol: float, atol: float, dtype) -> None:
    if not (0 < rtol < 1) or not (0 < atol < np.inf):
        raise ValueError(
            f"rtol must lie in (0, 1) and atol in (0, inf); got rtol={rtol}, atol={atol}."
        )
    floor = 100 * float(jnp.finfo(dtype).eps)
    if rtol < floor:
        advice = f"use rtol >= {floor:.2g}"
        if jnp.finfo(dtype).bits < 64:
            advice += (
                ", or enable float64 at start-up with jax.config.update('jax_enable_x64', True)"
            )
        raise ValueError(
            f"rtol={rtol:g} cannot be honoured in {jnp.dtype(dtype).name} (machine epsilon "
            f"{jnp.finfo(dtype).eps:.2g}); {advice}."
        )


def _sample_times(t0, t1, num_points: int, ts: ArrayLike | None) -> Array:
    if ts is None:
        if int(num_points) < 2:
            raise ValueError(f"num_points must be at least 2, got {num_points}.")
        return jnp.linspace(t0, t1, int(num_points))
    ts = jnp.asarray(ts, dtype=float)
    if ts.ndim != 1 or ts.size == 0:
        raise ValueError(f"ts must be a non-empty 1-D array of times, got shape {ts.shape}.")
    values, bounds = concrete_values(ts), (concrete_values(t0), concrete_values(t1))
    if values is not None and None not in bounds:
        if np.any(np.diff(values) < 0) or values[0] < bounds[0] or values[-1] > bounds[1]:
            raise ValueError("ts must be non-decreasing and lie within [t0, t1].")
    return ts


def simulate(
    model: RollingSphere,
    y0: ArrayLike,
    t1: ArrayLike,
    *,
    t0: ArrayLike = 0.0,
    num_points: int = 1001,
    ts: ArrayLike | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_steps: int = DEFAULT_MAX_STEPS,
    events: Sequence[Event] = (),
    throw: bool = False,
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> Trajectory:
    """Integrate the rolling sphere from y0 = (rho, rhodot, phi, phidot) over [t0, t1].

    **Arguments:**
    - `model`: a `RollingSphere`.
    - `y0`: the initial state in the paper's order, shape (4,), or (N, 4) for a batch.
    - `t1`, `t0`: the time span (scalars, t1 > t0).
    - `num_points`: number of evenly spaced samples, used when `ts` is None.
    - `ts`: explicit sample times within [t0, t1].
    - `rtol`, `atol`: tolerances on the dimensionless state (see `RollingSphere.natural_scales`).
    - `max_steps`: the most steps a solve may take; reaching it gives status MAX_STEPS.
    - `events`: functions `event(t, y, model) -> float`; a sign change stops with status EVENT.
      The solve also stops, at the root, where the normal force reaches zero (LIFTOFF), where
      the friction reaches `model.mu_static` N (SLIP), and at a singular point or the edge of the
      surface's domain (SINGULAR). A state that already lifts off or slips stops at t0.
    - `throw`: raise `SimulationError` if an unbatched solve does not succeed.
    - `adjoint`: how diffrax differentiates the solve; None is reverse mode with recursive
      checkpointing (`jax.grad`), `diffrax.ForwardMode()` allows `jax.jvp` and `jax.jacfwd`.

    **Returns:** a `Trajectory`. Batches never raise: each element carries its own status; an
    invalid element gets INVALID_INPUT. An invalid unbatched `y0` raises `ValueError`.
    """
    if not isinstance(model, RollingSphere):
        raise ValueError(f"simulate needs a RollingSphere, got {type(model).__name__}.")
    y0 = jnp.asarray(y0, dtype=float)
    if y0.shape[-1:] != (4,) or y0.ndim not in (1, 2):
        raise ValueError(
            f"y0 must have shape (4,) or (N, 4) in the order (rho, rhodot, phi, phidot); got "
            f"shape {y0.shape}."
        )
    t0, t1 = jnp.asarray(t0, dtype=float), jnp.asarray(t1, dtype=float)
    if t0.ndim or t1.ndim:
        raise ValueError("t0 and t1 must be scalars.")
    span = concrete_values(t1 - t0)
    if span is not None and not (np.isfinite(span) and span > 0):
        raise ValueError(f"t1 must be finite and greater than t0; got t0={t0}, t1={t1}.")
    _check_tolerances(rtol, atol, jnp.result_type(y0, *jax.tree.leaves(model)))
    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps}.")
    ts = _sample_times(t0, t1, num_points, ts)

    batch = y0.reshape(-1, 4)
    initial, initial_index = _initial_statuses(model, {}, batch)
    initial_values = concrete_values(initial)
    if y0.ndim == 1 and initial_values is not None and initial_values[0] == Status.INVALID_INPUT:
        raise ValueError(
            f"y0={np.asarray(y0)} is not a valid initial state: it must be finite, with rho > 0 "
            "inside the surface's domain."
        )
    events = tuple(events)
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    # Tolerances are traced, so that solves at other tolerances share one compiled function.
    out = _solve_batch(
        model, {}, batch, initial, initial_index, ts, t0, t1, jnp.asarray(rtol, float),
        jnp.asarray(atol, float), int(max_steps), events, adjoint,
    )  # fmt: skip
    if y0.ndim == 1:
        out = tuple(x[0] for x in out)
    reasons = tuple(stop.reason for stop in all_stops(model, events))
    traj = Trajectory(model, ts, *out, stop_reasons=reasons)
    if throw:
        if y0.ndim != 1:
            raise ValueError("throw=True is for unbatched solves; batches report per element.")
        if int(traj.status) != Status.SUCCESS:
            raise SimulationError(traj.message)
    return traj


def simulate_to_end(
    model: RollingSphere, y0: ArrayLike, t1: ArrayLike, *, num_points: int = 1001, **options
) -> Trajectory:
    """Like `simulate` for one initial state, with `num_points` samples evenly spaced up to the
    time the solve reached (a second, identical solve samples them when it stops early), so a
    figure of a sphere that falls in at 13.5 s of 800 has all its samples where it moved.

    **Arguments:** as `simulate` (`t0`, `rtol`, `atol`, `max_steps`, `events`, `throw`,
    `adjoint`), except `ts`.

    **Returns:** a `Trajectory` whose last sample is at `t_end`.
    """
    if "ts" in options:
        raise ValueError("simulate_to_end chooses its own sample times; use simulate for ts.")
    if np.ndim(y0) != 1:
        raise ValueError("simulate_to_end takes one initial state of shape (4,).")
    traj = simulate(model, y0, t1, num_points=num_points, **options)
    t0 = options.get("t0", 0.0)
    if float(traj.t_end) >= float(t1) or float(traj.t_end) <= float(t0):
        return traj
    ts = jnp.linspace(t0, traj.t_end, int(num_points))
    return simulate(model, y0, t1, ts=ts, **options)

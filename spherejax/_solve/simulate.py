"""simulate(): integrate any model with the solve kernel, with status codes, events and batching."""

from collections.abc import Sequence

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

from .._core.checks import concrete_values
from .._core.status import Status
from .._core.types import Array, ArrayLike
from .._models.abstract import AbstractModel
from .._models.stops import Event, all_stops
from .batch import initial_statuses, solve_batch
from .kernel import DEFAULT_MAX_STEPS, SolveOptions
from .trajectory import Trajectory


class SimulationError(RuntimeError):
    """Raised by `simulate(..., throw=True)` when an unbatched solve does not succeed."""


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
    model: AbstractModel,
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
    """Integrate a model from y0 over [t0, t1].

    **Arguments:**
    - `model`: an `AbstractModel`: `RollingSphere` (state (rho, rhodot, phi, phidot), the
      paper's order) or `RollingBall` (state (x, xdot, y, ydot)).
    - `y0`: the initial state in the order of `model.state_names`, shape (d,), or (N, d) for a
      batch.
    - `t1`, `t0`: the time span (scalars, t1 > t0).
    - `num_points`: number of evenly spaced samples, used when `ts` is None.
    - `ts`: explicit sample times within [t0, t1].
    - `rtol`, `atol`, `max_steps`, `adjoint`: see `SolveOptions`.
    - `events`: functions `event(t, y, model) -> float`; a sign change stops with status EVENT.
      The solve also stops, at the root, where the normal force reaches zero (LIFTOFF), where
      the friction reaches `model.mu_static` N (SLIP), at a singular point or the edge of the
      surface's domain (SINGULAR), and where a ball of finite radius no longer fits the surface
      (BALL_DOES_NOT_FIT). A state that already lifts off or slips stops at t0.
    - `throw`: raise `SimulationError` if an unbatched solve does not succeed.

    **Returns:** a `Trajectory`. Batches never raise: each element carries its own status; an
    invalid element gets INVALID_INPUT. An invalid unbatched `y0` raises `ValueError`.
    """
    if not isinstance(model, AbstractModel):
        raise ValueError(
            f"simulate needs a model such as sj.RollingSphere, got {type(model).__name__}."
        )
    names = model.state_names
    dim = len(names)
    y0 = jnp.asarray(y0, dtype=float)
    if y0.shape[-1:] != (dim,) or y0.ndim not in (1, 2):
        raise ValueError(
            f"y0 must have shape ({dim},) or (N, {dim}) in the order ({', '.join(names)}); got "
            f"shape {y0.shape}."
        )
    t0, t1 = jnp.asarray(t0, dtype=float), jnp.asarray(t1, dtype=float)
    if t0.ndim or t1.ndim:
        raise ValueError("t0 and t1 must be scalars.")
    span = concrete_values(t1 - t0)
    if span is not None and not (np.isfinite(span) and span > 0):
        raise ValueError(f"t1 must be finite and greater than t0; got t0={t0}, t1={t1}.")
    options = SolveOptions(rtol, atol, max_steps, adjoint)
    ts = _sample_times(t0, t1, num_points, ts)

    batch = y0.reshape(-1, dim)
    initial, initial_index = initial_statuses(model, {}, batch)
    initial_values = concrete_values(initial)
    if y0.ndim == 1 and initial_values is not None and initial_values[0] == Status.INVALID_INPUT:
        raise ValueError(
            f"y0={np.asarray(y0)} is not a valid initial state of {type(model).__name__}: it "
            "must be finite and inside the surface's domain (RollingSphere: with rho > 0)."
        )
    events = tuple(events)
    out = solve_batch(model, {}, batch, initial, initial_index, ts, t0, t1, options, events)
    if y0.ndim == 1:
        out = jax.tree.map(lambda x: x[0], out)
    reasons = tuple(stop.reason for stop in all_stops(model, events))
    traj = Trajectory.from_solve(model, ts, out, reasons)
    if throw:
        if y0.ndim != 1:
            raise ValueError("throw=True is for unbatched solves; batches report per element.")
        if int(traj.status) != Status.SUCCESS:
            raise SimulationError(traj.message)
    return traj


def simulate_to_end(
    model: AbstractModel, y0: ArrayLike, t1: ArrayLike, *, num_points: int = 1001, **options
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
        raise ValueError("simulate_to_end takes one initial state, not a batch.")
    traj = simulate(model, y0, t1, num_points=num_points, **options)
    t0 = options.get("t0", 0.0)
    if float(traj.t_end) >= float(t1) or float(traj.t_end) <= float(t0):
        return traj
    ts = jnp.linspace(t0, traj.t_end, int(num_points))
    return simulate(model, y0, t1, ts=ts, **options)

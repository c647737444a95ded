"""How a solve watches its stop conditions, so that each one fires at its true time.

Three pieces, used together by `simulate` and `sweep`:

- `StopWatch`: the stop conditions on the solver's dimensionless state, each oriented to be
  positive at t0, folded into one condition, their minimum. It crosses zero exactly where the
  first of them does, so diffrax watches a single event and `which` names the stop afterwards.
- `GuardedSolver`: diffrax tests an event's sign at the ends of a step only. A condition that
  crosses zero and back within one step would go unseen, and one that crosses more than once
  would leave the root finder a choice of roots. This wrapper also follows each condition along
  the step's dense output (values and rates at nodes, cubic Hermite minima between them), and
  rejects (by an infinite error estimate, so that the controller shrinks the step) any step on
  which one becomes non-positive and positive again.
  It also records the end of the last accepted step in its state: under vmap, diffrax's event
  root find runs for every element once any has an event, and then gives an element that
  stopped for another reason the end of its last *attempted* step (NaN where that step left the
  surface's domain), so the solve's end is read from this record instead.
- `BracketingBisection`: the event time by bisection on the step's bracket [t_prev, t_next],
  where the condition is positive at one end and non-positive at the other. Newton's method
  (diffrax's usual choice) starts at t_next and, where the condition is not monotonic on the
  step, can leave the bracket and never converge: a lift-off whose N has a minimum inside its
  last step was reported as a numerical failure. Bisection cannot fail on a bracket.
"""

from collections.abc import Callable
from typing import ClassVar

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from .._core.status import Status
from .._core.types import Array, Float, Int, Scalar
from .._models.abstract import AbstractModel
from .._models.stops import Stop

NODES = 5
"""How many evenly spaced times of a step (its ends included) `GuardedSolver` checks."""


def _hermite_minimum(p0, p1, m0, m1):
    """The smallest value on [0, 1] of the cubic with values p0, p1 and slopes m0, m1 at 0, 1.

    Its extrema are the roots of p'(s) = A s^2 + B s + m0; elementwise.
    """
    a = 6 * (p0 - p1) + 3 * (m0 + m1)
    b = 6 * (p1 - p0) - 4 * m0 - 2 * m1
    discriminant = b**2 - 4 * a * m0
    root = jnp.sqrt(jnp.maximum(discriminant, 0.0))
    linear = jnp.abs(a) <= 1e-12 * (jnp.abs(b) + jnp.abs(m0))
    safe_a = jnp.where(linear, 1.0, a)
    safe_b = jnp.where(b == 0, 1.0, b)
    candidates = jnp.stack(
        [
            jnp.where(linear, -m0 / safe_b, (-b - root) / (2 * safe_a)),
            jnp.where(linear, -m0 / safe_b, (-b + root) / (2 * safe_a)),
        ]
    )
    s = jnp.clip(jnp.where(discriminant >= 0, candidates, 0.0), 0.0, 1.0)
    cubic = (
        (2 * s**3 - 3 * s**2 + 1) * p0
        + (s**3 - 2 * s**2 + s) * m0
        + (-2 * s**3 + 3 * s**2) * p1
        + (s**3 - s**2) * m1
    )
    return jnp.minimum(jnp.min(cubic, axis=0), jnp.minimum(p0, p1))


@eqx.filter_jit
def _stop_values(model, scales, stops, t, u):
    """The stop conditions at (t, u * scales); traced once per solve and reused by every node
    of the step guard and by the event."""
    y = u * scales
    return jnp.stack([stop.condition(t, y, model) for stop in stops])


class StopWatch(eqx.Module):
    """The stop conditions of one solve, on the dimensionless state u = y / scales.

    Each condition is multiplied by its orientation: -1 for a user event that is negative at t0,
    +1 otherwise, so that all of them are positive while the solve may go on. A condition that is
    not positive at t0 once oriented (exactly zero there, or a built-in stop that `initial_status`
    already reported) is not watched: it would otherwise hold the minimum at or below zero.

    **Arguments:** `model`, `scales` (the state's natural scales), `t0` and `u0` (the start),
    `stops` (the conditions, in the order of `all_stops`).
    """

    model: AbstractModel
    scales: Array
    orientation: Float[Array, " stops"]
    watched: Array
    stops: tuple[Stop, ...] = eqx.field(static=True)

    def __init__(self, model: AbstractModel, scales: Array, t0: Scalar, u0: Array, stops):
        self.model, self.scales, self.stops = model, scales, tuple(stops)
        user = jnp.asarray([stop.status == Status.EVENT for stop in self.stops])
        start = self.values(t0, u0)
        self.orientation = jnp.where(user & (start < 0), -1.0, 1.0)
        self.watched = self.orientation * start > 0

    def values(self, t: Scalar, u: Array) -> Float[Array, " stops"]:
        """Every stop condition at (t, y = u * scales), as given (not oriented)."""
        return _stop_values(self.model, self.scales, self.stops, t, u)

    def oriented(self, t: Scalar, u: Array) -> Float[Array, " stops"]:
        """The watched conditions oriented to be positive at t0; +inf for the others."""
        return jnp.where(self.watched, self.orientation * self.values(t, u), jnp.inf)

    def condition(self, t: Scalar, y: Array, args=None, **kwargs) -> Scalar:
        """The smallest oriented condition at the dimensionless state y: positive until the
        first stop (diffrax's cond_fn, called with keywords t and y)."""
        del args, kwargs
        return jnp.nanmin(self.oriented(t, y))

    def which(self, t: Scalar, u: Array) -> Int[Array, ""]:
        """The index of the stop that fired at an event state: the smallest condition there."""
        return jnp.argmin(jnp.nan_to_num(self.oriented(t, u), nan=jnp.inf))

    def event(self, rtol: float, span: Scalar) -> diffrax.Event:
        """A diffrax Event on `condition`, located by `BracketingBisection` (a down-crossing)."""
        return diffrax.Event(
            self.condition,
            root_finder=BracketingBisection(rtol=rtol, atol=rtol * span, flip=True),
            direction=False,
        )


class GuardedSolver(diffrax.AbstractWrappedSolver):
    """Wraps a solver; rejects a step on which the watched condition dips and recovers.

    The conditions (passed as diffrax's `args`, a `StopWatch`) are followed along the step's
    dense output (see `_recovers`). A step is rejected when one of them has a non-positive value
    followed by a positive one: it would cross zero more than once in the step, or cross and
    return unseen. An accepted step therefore holds at most one crossing, at its end,
    where diffrax's event sees it. The state is (the wrapped solver's state, t, y) with (t, y) the
    end of the last accepted step (diffrax keeps the state of rejected steps out).
    """

    solver: diffrax.AbstractSolver

    @property
    def term_structure(self):
        return self.solver.term_structure

    @property
    def interpolation_cls(self):  # type: ignore[override]
        return self.solver.interpolation_cls

    @property
    def scan_kind(self):
        """The wrapped Runge–Kutta solver's stage loop. diffrax's adjoints set it on a solver
        that leaves it None, which they cannot do through this wrapper: build the wrapped solver
        with the adjoint's choice (`_solve.stage_loop`)."""
        return self.solver.scan_kind

    def order(self, terms):
        return self.solver.order(terms)

    def error_order(self, terms):
        return self.solver.error_order(terms)

    def init(self, terms, t0, t1, y0, args):
        return self.solver.init(terms, t0, t1, y0, args), jnp.asarray(t0), y0

    def func(self, terms, t0, y0, args):
        return self.solver.func(terms, t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        y1, y_error, dense_info, inner_state, result = self.solver.step(
            terms, t0, t1, y0, args, solver_state[0], made_jump
        )
        recovers = jax.lax.stop_gradient(self._recovers(args, t0, t1, dense_info))
        y_error = jax.tree.map(lambda e: jnp.where(recovers, jnp.inf, e), y_error)
        return y1, y_error, dense_info, (inner_state, jnp.asarray(t1), y1), result

    def _recovers(self, watch: StopWatch, t0, t1, dense_info) -> Array:
        """Whether a watched condition is non-positive somewhere on the step and positive later.

        Each condition and its rate are taken at NODES times of the dense output; between two
        nodes its minimum is that of the cubic Hermite interpolant through them, so a dip
        narrower than the nodes' spacing is still seen.
        """
        interpolation = self.solver.interpolation_cls(t0=t0, t1=t1, **dense_info)

        def along(t):
            return jnp.where(watch.watched, watch.oriented(t, interpolation.evaluate(t)), 1.0)

        times = t0 + (t1 - t0) * jnp.linspace(0.0, 1.0, NODES)
        values, rates = jax.vmap(lambda t: jax.jvp(along, (t,), (jnp.ones_like(t),)))(times)
        slopes = (t1 - t0) / (NODES - 1) * rates
        minima = _hermite_minimum(values[:-1], values[1:], slopes[:-1], slopes[1:])
        # In time order: each node, then the smallest value before the next node.
        sequence = jnp.concatenate(
            [jnp.stack([values[:-1], minima], 1).reshape(-1, values.shape[1]), values[-1:]]
        )
        crossed = jnp.cumsum(sequence <= 0, axis=0) > 0
        return jnp.any(crossed[:-1] & (sequence[1:] > 0))


class Bracket(eqx.Module):
    """`BracketingBisection`'s state: the bracket's ends."""

    lower: Scalar
    upper: Scalar


class BracketingBisection(optx.AbstractRootFinder):
    """Bisection on [lower, upper] (optimistix's `options`) that stops when the bracket is
    narrower than atol + rtol |t|, whatever |f|.

    optimistix's Bisection also asks |f| < atol, which a condition with a steep slope in t may
    never meet in float64 at a large t; the event time's accuracy is the bracket's width.

    **Arguments:** `rtol`, `atol`; `flip`: False where f(lower) < 0 < f(upper), True where
    f(lower) > 0 > f(upper).
    """

    rtol: float
    atol: float
    flip: bool
    norm: ClassVar[Callable] = jnp.abs

    def init(self, fn, y, args, options, f_struct, aux_struct, tags) -> Bracket:
        del fn, y, args, aux_struct, tags
        ends = (jnp.asarray(options[end], f_struct.dtype) for end in ("lower", "upper"))
        return Bracket(*ends)

    def step(self, fn, y, args, options, state: Bracket, tags):
        """Keep the half of the bracket where f changes sign; the next t is its midpoint."""
        del options, tags
        value, aux = fn(y, args)
        below = (value < 0) ^ self.flip  # y is on the lower end's side of the root
        lower = jnp.where(below, y, state.lower)
        upper = jnp.where(below, state.upper, y)
        return lower + 0.5 * (upper - lower), Bracket(lower, upper), aux

    def terminate(self, fn, y, args, options, state: Bracket, tags):
        del fn, args, options, tags
        width = jnp.abs(state.upper - state.lower)
        return width < self.atol + self.rtol * jnp.abs(y), optx.RESULTS.successful

    def postprocess(self, fn, y, aux, args, options, state, tags, result):
        del fn, args, options, state, tags, result
        return y, aux, {}

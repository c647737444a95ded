"""How a solve watches its stop conditions, so that each one fires at its true time.

Three pieces, used together by `simulate` and `sweep`:

- `StopWatch`: the stop conditions on the solver's dimensionless state, each oriented to be
  positive at t0, folded into one condition, their minimum. It crosses zero exactly where the
  first of them does, so diffrax watches a single event and `which` names the stop afterwards.
- `GuardedSolver`: diffrax tests an event's sign at the ends of a step only. A condition that
  crosses zero and back within one step would go unseen, and one that crosses more than once
  would leave the root finder a choice of roots. This wrapper also follows each condition along
  the step's dense output (values and rates at nodes, the end's kept for the next step, and
  the cubic Hermite interpolant at points between them, allowing for that interpolant's own
  error), and rejects (by an infinite error estimate, so that the controller shrinks the step)
  any step on which one becomes non-positive and positive again.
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

import functools
from collections.abc import Callable
from typing import Any, ClassVar, NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .._core.status import Status
from .._core.types import Array, Float, Int, Scalar
from .._models.abstract import AbstractModel
from .._models.stops import Stop

NODES = 5
"""How many evenly spaced times of a step (its ends included) `GuardedSolver` checks."""


SAMPLES = 8
"""How many evenly spaced points of the cubic Hermite interpolant between two nodes the guard
checks (the first node included): with NODES, 33 points of a step."""


def _hermite_weights(nodes: int, samples: int) -> np.ndarray:
    """The matrix that maps the nodes' values and slopes (stacked, 2 nodes rows) to the cubic
    Hermite interpolant at `samples` points of each interval between nodes, and the last node.

    The slopes are the rates times the nodes' spacing, so each interval is [0, 1] in σ.
    """
    sigma = np.arange(samples) / samples
    basis = np.stack([2 * sigma**3 - 3 * sigma**2 + 1, sigma**3 - 2 * sigma**2 + sigma,
                      -2 * sigma**3 + 3 * sigma**2, sigma**3 - sigma**2], 1)  # fmt: skip
    weights = np.zeros(((nodes - 1) * samples + 1, 2 * nodes))
    for i in range(nodes - 1):
        rows = slice(i * samples, (i + 1) * samples)
        weights[rows, [i, nodes + i, i + 1, nodes + i + 1]] = basis
    weights[-1, nodes - 1] = 1.0
    return weights


_WEIGHTS = _hermite_weights(NODES, SAMPLES)


def _margin_weights(nodes: int, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """The matrices of the guard's allowance for its Hermite interpolant's own error.

    - `defects` (nodes - 2 rows): at each inner node, the cubic Hermite interpolant over the two
      intervals around it (from their outer nodes' values and slopes) minus the node's value,
      over 16. A cubic Hermite interpolant's error is f⁗/4! (s - a)² (s - b)², so on an
      interval half as long it is at most a sixteenth of that defect.
    - `shape` (a row per sampled point, a column per interval): 16 σ² (1 - σ)² in the point's
      interval, the error's shape over it: 0 at the nodes, 1 at the middle.
    """
    defects = np.zeros((nodes - 2, 2 * nodes))
    for j in range(1, nodes - 1):
        defects[j - 1, [j - 1, j + 1, j]] = [0.5, 0.5, -1.0]
        defects[j - 1, [nodes + j - 1, nodes + j + 1]] = [0.25, -0.25]
    sigma = np.arange(samples) / samples
    shape = np.zeros(((nodes - 1) * samples + 1, nodes - 1))
    for i in range(nodes - 1):
        shape[i * samples : (i + 1) * samples, i] = 16 * sigma**2 * (1 - sigma) ** 2
    return defects / 16, shape


_DEFECTS, _ERROR_SHAPE = _margin_weights(NODES, SAMPLES)
INTERPOLATION_SAFETY = 2.0
"""The factor on the estimated error of the guard's Hermite interpolant (`_margin_weights`) by
which a sampled point must clear zero to count as positive."""


def interval_errors(stacked: Array) -> Array:
    """Each interval's estimated Hermite error, from the nodes' values and slopes (`stacked`, as
    for `_WEIGHTS`): the larger of the defects at its two ends that are inner nodes."""
    defects = jnp.abs(jnp.asarray(_DEFECTS) @ stacked)
    none = jnp.zeros_like(defects[:1])
    return jnp.maximum(jnp.concatenate([none, defects]), jnp.concatenate([defects, none]))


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


class GuardState(NamedTuple):
    """`GuardedSolver`'s state: the wrapped solver's, and the end of the last accepted step,
    its time `t`, state `u`, and the watched conditions' values and rates there (`node`).
    diffrax keeps the state of a rejected step out, so a retried step starts from the same."""

    inner: Any
    t: Array
    u: Array
    node: tuple[Array, Array]


def _node(watch: StopWatch, t, u, du_dt) -> tuple[Array, Array]:
    """The watched conditions (1 for the others) at (t, u) and their rates where u moves at
    du_dt."""

    def watched(t, u):
        return jnp.where(watch.watched, watch.oriented(t, u), 1.0)

    return jax.jvp(watched, (t, u), (jnp.ones_like(t), du_dt))


class GuardedSolver(diffrax.AbstractWrappedSolver):
    """Wraps a solver; rejects a step on which the watched condition dips and recovers.

    The conditions (passed as diffrax's `args`, a `StopWatch`) are followed along the step's
    dense output (see `_recovers`). A step is rejected when one of them has a non-positive value
    followed by a positive one: it would cross zero more than once in the step, or cross and
    return unseen. An accepted step therefore holds at most one crossing, at its end,
    where diffrax's event sees it. Its state is a `GuardState`.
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
        node = jax.lax.stop_gradient(_node(args, t0, y0, terms.vf(t0, y0, args)))
        return GuardState(self.solver.init(terms, t0, t1, y0, args), jnp.asarray(t0), y0, node)

    def func(self, terms, t0, y0, args):
        return self.solver.func(terms, t0, y0, args)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        y1, y_error, dense_info, inner_state, result = self.solver.step(
            terms, t0, t1, y0, args, solver_state.inner, made_jump
        )
        recovers, end = jax.lax.stop_gradient(
            self._recovers(args, t0, t1, dense_info, solver_state.node)
        )
        y_error = jax.tree.map(lambda e: jnp.where(recovers, jnp.inf, e), y_error)
        return y1, y_error, dense_info, GuardState(inner_state, jnp.asarray(t1), y1, end), result

    def _recovers(self, watch: StopWatch, t0, t1, dense_info, start) -> tuple[Array, tuple]:
        """Whether a watched condition is non-positive somewhere on the step and positive later,
        and the conditions' values and rates at the step's end (the next step's `start`).

        Each condition and its rate are taken at NODES times of the dense output, the first of
        them (`start`) kept from the step before; between two nodes the cubic Hermite
        interpolant through them is checked at SAMPLES points, so a dip narrower than the nodes'
        spacing is still seen (one matrix product for all of them). A point counts as
        non-positive where it clears zero by less than INTERPOLATION_SAFETY times the
        interpolant's estimated error there (`_margin_weights`).
        """
        # Dopri8's dense output depends on t only through s = (t - t0) / (t1 - t0): on the unit
        # step, the nodes' interpolation weights are constants, one matrix product for a batch.
        unit = self.solver.interpolation_cls(t0=0.0, t1=1.0, **dense_info)
        fractions = np.linspace(0.0, 1.0, NODES)[1:]
        points, velocities = jax.vmap(lambda s: jax.jvp(unit.evaluate, (s,), (1.0,)))(fractions)
        times = t0 + (t1 - t0) * fractions
        later_values, later_rates = jax.vmap(functools.partial(_node, watch))(
            times, points, velocities / (t1 - t0)
        )
        values = jnp.concatenate([start[0][None], later_values])
        rates = jnp.concatenate([start[1][None], later_rates])
        slopes = (t1 - t0) / (NODES - 1) * rates
        stacked = jnp.concatenate([values, slopes])
        sequence = jnp.asarray(_WEIGHTS) @ stacked  # in time order
        # A point that clears zero by less than the interpolant's estimated error counts as
        # low: the step is rejected, and a shorter one resolves the dip or shows there is none.
        allowance = INTERPOLATION_SAFETY * (jnp.asarray(_ERROR_SHAPE) @ interval_errors(stacked))
        lower = sequence - allowance
        # Non-positive at one point and positive at a later one: the first such point comes
        # before the last positive one.
        order = np.arange(sequence.shape[0])[:, None]
        first_low = jnp.min(jnp.where(lower <= 0, order, sequence.shape[0]), axis=0)
        last_high = jnp.max(jnp.where(sequence > 0, order, -1), axis=0)
        return jnp.any(first_low < last_high), (values[-1], rates[-1])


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

"""The machinery under `spherejax.fit`: constrained parameters, two optimisers, covariances.

A fit optimises an unconstrained vector u. Each fitted quantity maps from u smoothly onto its
allowed range: 0 <= k <= 2/3 by a logistic, m, g, drag and friction coefficients > 0 by exp,
rho0 beyond the surface's inner edge by edge + exp, everything else linearly with its own
scale, so every component of u is of order one. Results are always reported in the user's
own parameters.
"""

import dataclasses
import sys
from collections.abc import Callable, Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import optimistix as optx
from tqdm.auto import tqdm

from .._caching.trace_cache import persistent_jit
from .._models.abstract import AbstractModel
from .._models.params import get_parameter, with_parameters

K_RANGE = (0.0, 2.0 / 3.0)
_POSITIVE_ROOTS = ("m", "g", "mu_static", "rolling_resistance", "resistance_speed", "drag")


def _kind(path: str) -> str:
    if path == "k":
        return "unit_interval"
    if path.split(".")[0] in _POSITIVE_ROOTS:
        return "positive"
    return "linear"


class Parametrisation(eqx.Module):
    """Maps between the fitted model and initial state and one unconstrained vector u.

    A pytree (its arrays are leaves, its names static), so that fits of models of one structure
    share their compiled optimiser steps (see `levenberg_marquardt`).
    """

    model: AbstractModel
    y0: jax.Array
    paths: tuple[str, ...] = eqx.field(static=True)
    state_names: tuple[str, ...] = eqx.field(static=True)
    scales: dict

    @classmethod
    def build(cls, model, y0, paths: Sequence[str], state_names: Sequence[str]):
        y0 = jnp.asarray(y0, dtype=float)
        for name in state_names:
            if name not in model.state_names:
                raise ValueError(f"fit_y0 names must be among {model.state_names}, got {name!r}.")
        scales = {}
        for path in paths:
            value = np.asarray(get_parameter(model, path))
            kind = _kind(path)
            if kind == "positive" and np.any(value <= 0):
                raise ValueError(
                    f"{path}={value} must start > 0 to be fitted (it is fitted as exp(u))."
                )
            if kind == "unit_interval" and not np.all((value > 0) & (value < K_RANGE[1])):
                raise ValueError(f"k={value} must start inside (0, 2/3) to be fitted.")
            scales[path] = np.where(np.abs(value) > 0, np.abs(value), 1.0)
        natural = np.asarray(model.natural_scales(y0))
        for name in state_names:
            scales[name] = natural[model.state_names.index(name)]
        return cls(model, y0, tuple(paths), tuple(state_names), scales)

    def _forward(self, kind: str, u, scale):
        if kind == "unit_interval":
            return K_RANGE[0] + (K_RANGE[1] - K_RANGE[0]) * jax.nn.sigmoid(u)
        if kind == "positive":
            return jnp.exp(u)
        return u * scale

    def _inverse(self, kind: str, value, scale):
        if kind == "unit_interval":
            x = (value - K_RANGE[0]) / (K_RANGE[1] - K_RANGE[0])
            return jnp.log(x) - jnp.log1p(-x)
        if kind == "positive":
            return jnp.log(value)
        return value / scale

    def initial(self) -> dict:
        u = {
            p: self._inverse(_kind(p), get_parameter(self.model, p), self.scales[p])
            for p in self.paths
        }
        for name in self.state_names:
            value = self.y0[self.model.state_names.index(name)]
            if name == "rho":  # the polar model's radius stays beyond the surface's inner edge
                u[name] = jnp.log(value - self.model.surface.inner_edge())
            else:
                u[name] = self._inverse("linear", value, self.scales[name])
        return u

    def unpack(self, u: dict) -> tuple[AbstractModel, jax.Array]:
        """The model and initial state that u stands for."""
        values = {p: self._forward(_kind(p), u[p], self.scales[p]) for p in self.paths}
        model = with_parameters(self.model, values)
        y0 = self.y0
        for name in self.state_names:
            i = self.model.state_names.index(name)
            if name == "rho":
                value = model.surface.inner_edge() + jnp.exp(u[name])
            else:
                value = u[name] * self.scales[name]
            y0 = y0.at[i].set(value)
        return model, y0

    def physical(self, u: dict) -> dict:
        """The fitted values in the user's parameters: {path or state name: value}."""
        model, y0 = self.unpack(u)
        values = {p: get_parameter(model, p) for p in self.paths}
        values.update({n: y0[self.model.state_names.index(n)] for n in self.state_names})
        return values


@dataclasses.dataclass
class OptimiseOutcome:
    """Where an optimiser ended: `u`, the loss `history` and `trail` (u after each step, a
    leading axis of steps), `steps`, `converged` and `reason` by the optimiser's own test, and
    how it `stopped`: "small_step" (that test passed), "flat" (the loss stopped improving),
    "budget" or "failed" (see `verdict.judge`)."""

    u: dict
    history: list
    steps: int
    converged: bool
    reason: str
    trail: dict
    stopped: str


def _progress(steps: int, progress: bool, desc: str):
    return tqdm(total=steps, desc=desc, disable=not (progress and sys.stderr.isatty()))


_LM_OPTIONS = {"jac": "fwd"}


def _with_no_aux(u, residuals):
    return residuals(u), None


@persistent_jit
def _lm_run(solver, residuals, u0, steps: int):
    """Up to `steps` steps of `solver` from u0, in one compiled loop, so that its trace is kept
    across processes (the solver's state, which holds a traced function, never leaves it).

    Returns (u, steps taken, done, converged, finite, loss history NaN-padded to `steps`, and
    the trail of u after each step, likewise); a step that leaves u non-finite ends the loop
    with u before it, and is not counted.
    """
    f_struct, aux_struct = jax.eval_shape(_with_no_aux, u0, residuals)
    state = solver.init(_with_no_aux, u0, residuals, _LM_OPTIONS, f_struct, aux_struct, frozenset())
    state, static = eqx.partition(state, eqx.is_array)  # the loop carries arrays only

    def running(carry):
        _, _, i, done, _, finite, _, _ = carry
        return (i < steps) & ~done & finite

    def step(carry):
        u, state, i, _, _, _, history, trail = carry
        state = eqx.combine(state, static)
        new_u, state, _ = solver.step(_with_no_aux, u, residuals, _LM_OPTIONS, state, frozenset())
        done, result = solver.terminate(
            _with_no_aux, new_u, residuals, _LM_OPTIONS, state, frozenset()
        )
        finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(new_u)]))
        loss = 0.5 * jnp.sum(state.f_info.residual**2)
        u = jax.tree.map(lambda new, old: jnp.where(finite, new, old), new_u, u)
        history = jnp.where(finite, history.at[i].set(loss), history)
        trail = jax.tree.map(lambda t, x: jnp.where(finite, t.at[i].set(x), t), trail, u)
        converged = result == optx.RESULTS.successful
        state = eqx.filter(state, eqx.is_array)
        done = done & finite
        return u, state, i + finite.astype(i.dtype), done, converged, finite, history, trail

    trail = jax.tree.map(lambda x: jnp.full((steps, *jnp.shape(x)), jnp.nan), u0)
    start = (u0, state, jnp.asarray(0), jnp.asarray(False), jnp.asarray(False),
             jnp.asarray(True), jnp.full(steps, jnp.nan), trail)  # fmt: skip
    u, _, taken, done, converged, finite, history, trail = jax.lax.while_loop(running, step, start)
    return u, taken, done, converged, finite, history, trail


def levenberg_marquardt(
    residuals: eqx.Module, u0: dict, *, steps: int, rtol: float, atol: float, progress: bool
) -> OptimiseOutcome:
    """optimistix Levenberg-Marquardt, stepped in one compiled loop that records the loss.

    `residuals` is a callable pytree u -> residual vector (its data are leaves, not constants),
    so a second fit of a model of the same structure reuses the compiled loop. The Jacobian is
    forward mode (a few parameters against many residuals). The progress bar advances once, by
    the steps taken, when the loop ends.
    """
    solver = optx.LevenbergMarquardt(rtol=rtol, atol=atol)
    with _progress(steps, progress, "fit (Levenberg-Marquardt)") as bar:
        u, taken, done, converged, finite, history, trail = _lm_run(solver, residuals, u0, steps)
        taken = int(taken)
        history = [float(loss) for loss in np.asarray(history)[:taken]]
        trail = {key: np.asarray(value)[:taken] for key, value in trail.items()}
        bar.update(taken)
        if history:
            bar.set_postfix(loss=f"{history[-1]:.3e}")
    if not bool(finite):
        reason = "the optimiser produced a non-finite step"
        return OptimiseOutcome(u, history, taken, False, reason, trail, "failed")
    if bool(done):
        ok = bool(converged)
        reason = "converged" if ok else "the optimiser stopped without converging"
        return OptimiseOutcome(
            u, history, taken, ok, reason, trail, "small_step" if ok else "failed"
        )
    reason = f"no convergence within {steps} steps"
    return OptimiseOutcome(u, history, steps, False, reason, trail, "budget")


def adam(
    loss_fn: Callable, u0: dict, *, steps: int, learning_rate: float, rtol: float,
    progress: bool, gradient: str = "reverse",
) -> OptimiseOutcome:  # fmt: skip
    """optax Adam with a cosine-decayed learning rate; stops when the loss stops improving.

    `gradient`: "reverse" (`jax.value_and_grad`) or "forward" (`jax.jacfwd`, one tangent per
    parameter).
    """
    schedule = optax.cosine_decay_schedule(learning_rate, steps, alpha=1e-2)
    optimiser = optax.adam(schedule)
    if gradient == "reverse":
        value_and_grad = jax.value_and_grad(loss_fn)
    else:
        value_and_grad = lambda u: (loss_fn(u), jax.jacfwd(loss_fn)(u))  # noqa: E731

    @eqx.filter_jit
    def step(u, opt_state):
        loss, grad = value_and_grad(u)
        updates, opt_state = optimiser.update(grad, opt_state, u)
        return optax.apply_updates(u, updates), opt_state, loss

    u, opt_state, history, trail = u0, optimiser.init(u0), [], []
    window = 20

    def outcome(taken, converged, reason, stopped):
        stacked = {key: np.asarray([t[key] for t in trail]).reshape(
            len(trail), *np.shape(u0[key])) for key in u0}  # fmt: skip
        return OptimiseOutcome(u, history, taken, converged, reason, stacked, stopped)

    with _progress(steps, progress, "fit (Adam)") as bar:
        for i in range(steps):
            new_u, opt_state, loss = step(u, opt_state)
            loss = float(loss)
            if not np.isfinite(loss):
                return outcome(i, False, "the loss became non-finite", "failed")
            history.append(loss)
            trail.append(u)  # the point whose loss this is
            u = new_u
            bar.update(1)
            bar.set_postfix(loss=f"{loss:.3e}")
            if len(history) > window:
                before = history[-window - 1]
                if before - min(history[-window:]) <= rtol * abs(before):
                    return outcome(i + 1, True, "converged", "flat")
    return outcome(steps, False, f"no convergence within {steps} steps", "budget")

"""Floquet multipliers: the eigenvalues of the monodromy matrix dy(T)/dy0 over one period.

The monodromy is the solution at T of the variational equations dPhi/dt = (df/dy) Phi,
Phi(0) = I, integrated as part of the state with the orbit itself, so that the adaptive step
controller measures the error of Phi as well as of y. (Forward-mode differentiation of an
adaptive solve, `jax.jacfwd` through `simulate`, controls the error of y alone: at an
equilibrium, such as the rotating saddle's centre, the steps then grow without bound and the
derivative is wrong.) df/dy comes from `jax.linearize` of the model's vector field, so the
multipliers are exact derivatives of the equations of motion, and differentiable in turn in
forward mode (`jax.jvp`, `jax.jacfwd`), which is what the implicit function theorem of a root
find on them needs.
A moving surface's angle is driven, not a state one may perturb: the monodromy acts on the
other components.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp

from .._caching.trace_cache import persistent_jit
from .._core.checks import check_parameter, concrete_values
from .._core.status import Status
from .._core.types import Array, ArrayLike, Complex, Float, Int, Scalar
from .._models.abstract import AbstractModel
from .._solve.kernel import check_tolerances, status_from_result

DRIVEN = ("surface_angle",)
"""State components whose motion is prescribed, left out of the monodromy."""


class Floquet(eqx.Module):
    """The result of `floquet_multipliers`.

    **Fields:** `multipliers` (the monodromy's eigenvalues, complex, largest modulus first),
    `monodromy` (dy(T)/dy0 over the components `names`), `status` (an `sj.Status` code: SUCCESS
    when the period was integrated), `num_steps`, `names` (the perturbed state components).
    """

    multipliers: Complex[Array, " d"]
    monodromy: Float[Array, "d d"]
    status: Int[Array, ""]
    num_steps: Int[Array, ""]
    names: tuple[str, ...] = eqx.field(static=True)

    @property
    def max_modulus(self) -> Scalar:
        """The largest |multiplier|: above 1 the periodic motion is linearly unstable."""
        return jnp.abs(self.multipliers[0])


def free_components(model: AbstractModel) -> tuple[int, ...]:
    """The indices of the state components one may perturb (all but driven ones)."""
    return tuple(i for i, name in enumerate(model.state_names) if name not in DRIVEN)


def floquet_multipliers(
    model: AbstractModel,
    y0: ArrayLike,
    period: ArrayLike,
    *,
    rtol: ArrayLike = 1e-10,
    atol: ArrayLike = 1e-10,
    max_steps: int = 100_000,
) -> Floquet:
    """The Floquet multipliers of the motion from y0 over `period`.

    For a periodic orbit (or an equilibrium of a system periodic in time, such as a ball at the
    centre of a turning saddle with `period` = pi / omega) they decide linear stability: all
    on the unit circle is stable, any outside unstable.

    **Arguments:**
    - `model`: any model (`RollingBall` on a `Rotating` surface, `RollingSphere`, ...).
    - `y0`: the state at the start of the period.
    - `period`: T > 0.
    - `rtol`, `atol`: tolerances on the dimensionless state and its variations.
    - `max_steps`: the step budget; reaching it gives status MAX_STEPS.

    **Returns:** a `Floquet` with `multipliers`, `monodromy`, `status` and `num_steps`.
    """
    check_tolerances(rtol, atol)
    y0, period = jnp.asarray(y0, dtype=float), jnp.asarray(period, dtype=float)
    names = model.state_names
    if y0.shape != (len(names),):
        raise ValueError(
            f"floquet_multipliers: y0 must have shape ({len(names)},) in the order "
            f"({', '.join(names)}); got shape {y0.shape}."
        )
    valid = concrete_values(model.valid_state(y0))
    if valid is not None and not bool(valid):
        raise ValueError(f"floquet_multipliers: y0={y0} is not a valid state of the model.")
    check_parameter("floquet_multipliers", "period", period, "> 0", lambda v: v > 0)
    free = free_components(model)
    monodromy, status, steps = _monodromy(model, y0, period, rtol, atol, max_steps, free)
    multipliers = jnp.linalg.eigvals(monodromy)
    order = jnp.argsort(-jnp.abs(multipliers))
    return Floquet(multipliers[order], monodromy, status, steps, tuple(names[i] for i in free))


@persistent_jit
def _monodromy(model, y0, period, rtol, atol, max_steps, free):
    model = model.prepared()
    scales = model.natural_scales(y0)
    free = jnp.asarray(free)

    def field(t, state, args):
        u, variations = state
        values, tangent = jax.linearize(lambda v: model.vector_field(t, v * scales) / scales, u)
        return values, jax.vmap(tangent, in_axes=1, out_axes=1)(variations)

    start = (y0 / scales, jnp.eye(y0.shape[0])[:, free])
    # A traced period is checked here, not by diffrax (a host callback): INVALID_INPUT below.
    valid = period > 0
    span = jnp.where(valid, period, 1.0)
    controller = diffrax.PIDController(rtol=rtol, atol=atol, dtmin=1e-13 * span)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Dopri8(),
        0.0,
        span,
        None,
        start,
        stepsize_controller=controller,
        saveat=diffrax.SaveAt(t1=True),
        max_steps=max_steps,
        throw=False,
        adjoint=diffrax.ForwardMode(),
    )
    variations = sol.ys[1][0]
    monodromy = scales[free][:, None] * variations[free] / scales[free][None, :]
    status = status_from_result(sol.result, Status.SUCCESS)
    status = jnp.where(jnp.all(jnp.isfinite(monodromy)), status, Status.NONFINITE)
    monodromy = jnp.where(jnp.isfinite(monodromy), monodromy, 0.0)
    status = jnp.where(valid, status, Status.INVALID_INPUT)
    return jnp.where(valid, monodromy, jnp.nan), status, sol.stats["num_steps"]

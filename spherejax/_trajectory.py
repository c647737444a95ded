"""Trajectory: the samples of a solve, its status, and quantities derived from the samples."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._model import RollingSphere
from ._status import Status
from ._types import Array, Float, Int


def _per_state(method, ys: Array) -> Array:
    """Apply a model method of one state (4,) -> () to samples of any batch shape (..., 4)."""
    return jnp.vectorize(method, signature="(4)->()")(ys)


def relative_energy_change(model: RollingSphere, y0: Array, states: Array) -> Array:
    """The largest |E - E0| over states (..., 4), relative to T0 + |V0| at y0.

    Absolute where T0 + |V0| is 0; NaN states are skipped. Without drag it is the integration
    error, with drag the energy dissipated.
    """
    scale = jnp.abs(model.kinetic_energy(y0)) + jnp.abs(model.potential_energy(y0))
    scale = jnp.where(scale > 0, scale, 1.0)
    return jnp.nanmax(jnp.abs(_per_state(model.energy, states) - model.energy(y0))) / scale


class Trajectory(eqx.Module):
    """The result of `simulate`. Sample fields are (T,) or (N, T); samples after `t_end` are NaN.

    **Fields:** `model`, `t` (T,), `ys` (the samples in the paper's order, (..., T, 4)), `status`
    (an `sj.Status` code per solve), `t_end` (the time reached), `num_steps`, `y_end` (the state
    at `t_end`), `stop_index` (which stop condition ended the solve, -1 for none) and
    `stop_reasons` (a sentence for each stop condition).
    """

    model: RollingSphere
    t: Float[Array, " T"]
    ys: Float[Array, "*batch T 4"]
    status: Int[Array, "*batch"]
    t_end: Float[Array, "*batch"]
    num_steps: Int[Array, "*batch"]
    y_end: Float[Array, "*batch 4"]
    stop_index: Int[Array, "*batch"]
    stop_reasons: tuple[str, ...] = eqx.field(static=True)

    @property
    def rho(self) -> Array:
        return self.ys[..., 0]

    @property
    def rhodot(self) -> Array:
        return self.ys[..., 1]

    @property
    def phi(self) -> Array:
        return self.ys[..., 2]

    @property
    def phidot(self) -> Array:
        return self.ys[..., 3]

    @property
    def x(self) -> Array:
        return self.rho * jnp.cos(self.phi)

    @property
    def y(self) -> Array:
        return self.rho * jnp.sin(self.phi)

    @property
    def z(self) -> Array:
        return jnp.vectorize(self.model.surface.height)(self.rho)

    @property
    def kinetic_energy(self) -> Array:
        return _per_state(self.model.kinetic_energy, self.ys)

    @property
    def potential_energy(self) -> Array:
        return _per_state(self.model.potential_energy, self.ys)

    @property
    def energy(self) -> Array:
        return _per_state(self.model.energy, self.ys)

    @property
    def angular_momentum(self) -> Array:
        """L_z = m rho^2 phidot (eq. 19)."""
        return _per_state(self.model.angular_momentum, self.ys)

    @property
    def normal_force(self) -> Array:
        """The physical normal force N = m (a.n + g n_z); negative means the sphere would leave."""
        return _per_state(self.model.normal_force, self.ys)

    @property
    def normal_force_paper(self) -> Array:
        """The paper's eq. (61): m ((1 + k) a.n + g n_z)."""
        return _per_state(self.model.normal_force_paper, self.ys)

    @property
    def friction_force(self) -> Array:
        """|f| = k m |a_t|, the static friction that rolling requires."""
        return _per_state(self.model.friction_force, self.ys)

    @property
    def speed(self) -> Array:
        return _per_state(self.model.speed, self.ys)

    @property
    def batched(self) -> bool:
        return self.ys.ndim == 3

    @property
    def message(self) -> str:
        """A sentence about the status: for one solve, what happened; for a batch, the counts."""
        codes = np.asarray(self.status)
        if codes.ndim == 0:
            status = Status(int(codes))
            head = f"{status.name} at t = {float(self.t_end):.10g}: "
            index = int(self.stop_index)
            if index < 0:
                return head + status.message
            reason = self.stop_reasons[index]
            return f"{head}{reason[0].upper()}{reason[1:]}. {status.message}"
        values, counts = np.unique(codes, return_counts=True)
        parts = ", ".join(f"{n} {Status(int(c)).name}" for c, n in zip(values, counts, strict=True))
        return f"{codes.size} solves: {parts}."

"""Trajectory: the samples of a solve, its status, and quantities derived from the samples."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._model import RollingSphere
from ._status import STATUS_ATTRS, Status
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


OBSERVABLES = {
    "rho": ("m", "radial coordinate of the contact point"),
    "rhodot": ("m/s", "radial velocity"),
    "phi": ("rad", "azimuth"),
    "phidot": ("rad/s", "angular velocity about the vertical axis"),
    "x": ("m", "x = rho cos(phi)"),
    "y": ("m", "y = rho sin(phi)"),
    "z": ("m", "height on the surface"),
    "speed": ("m/s", "speed |v|"),
    "kinetic_energy": ("J", "kinetic energy T, eq. (9)"),
    "potential_energy": ("J", "potential energy V = m g z, eq. (5)"),
    "energy": ("J", "total energy E = T + V"),
    "angular_momentum": ("kg m^2/s", "L_z = m rho^2 phidot, eq. (19)"),
    "normal_force": ("N", "physical normal force m (a.n + g n_z); < 0 would leave the surface"),
    "normal_force_paper": ("N", "the paper's Lagrange multiplier, eq. (61)"),
    "friction_force": ("N", "static friction that rolling requires, k m |a_t|"),
}
"""Every sampled quantity of a Trajectory: name -> (units, description). Units are SI for the
paper's cases; any consistent set of units works."""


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

    def observables(self) -> dict[str, np.ndarray]:
        """`t` and every quantity of `OBSERVABLES` as NumPy arrays ((T,) or (N, T))."""
        return {"t": np.asarray(self.t)} | {
            name: np.asarray(getattr(self, name)) for name in OBSERVABLES
        }

    def to_xarray(self):
        """The samples as an `xarray.Dataset` (dimension `t`, and `trajectory` for a batch), with
        units and descriptions as attributes, the status per solve, and the model's parameters
        (by path) and the status message as attributes. `.to_dataframe()` gives pandas."""
        import xarray as xr

        from ._params import get_parameter, parameter_paths

        dims = ("trajectory", "t") if self.batched else ("t",)
        data = self.observables()
        variables = {
            name: (dims, data[name], {"units": units, "long_name": text})
            for name, (units, text) in OBSERVABLES.items()
        }
        per_solve = dims[:-1]
        variables["status"] = (per_solve, np.asarray(self.status, dtype=np.int32), STATUS_ATTRS)
        variables["t_end"] = (per_solve, np.asarray(self.t_end), {"units": "s"})
        variables["num_steps"] = (per_solve, np.asarray(self.num_steps, dtype=np.int32), {})
        attrs = {"model": type(self.model).__name__, "message": self.message}
        for path in parameter_paths(self.model):
            attrs[path] = np.asarray(get_parameter(self.model, path), dtype=float)
        coords = {"t": ("t", data["t"], {"units": "s", "long_name": "time"})}
        return xr.Dataset(variables, coords=coords, attrs=attrs)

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

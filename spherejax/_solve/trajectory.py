"""Trajectory: the samples of a solve, its status, and quantities derived from the samples."""

import functools
from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._caching.trace_cache import persistent_jit
from .._core.modes import MODE_ATTRS
from .._core.status import STATUS_ATTRS, Status
from .._core.types import Array, Float, Int
from .._models.abstract import AbstractModel, per_state
from .kernel import SolveOutput


@persistent_jit
def _of_each_state(model: AbstractModel, name: str, ys: Array) -> Array:
    """The model's method `name` of one state (`position` and `contact_point` (3,),
    `polar_state` (4,), any observable a scalar) at each state of `ys` (..., d), compiled in one
    function (op by op, a trajectory's observables took seconds)."""
    dim = len(model.state_names)
    vectors = {"position": model.position, "contact_point": model.contact_point}
    if name in vectors:
        return jnp.vectorize(vectors[name], signature=f"({dim})->(3)")(ys)
    if name == "polar_state":
        return jnp.vectorize(model.polar_state, signature=f"({dim})->(4)")(ys)
    return per_state(model, functools.partial(model.observable, name), ys)


class ContactEvents(NamedTuple):
    """A trajectory's transitions between contact modes, padded with NaN and -1."""

    t: Float[Array, "*batch E"]
    kind: Int[Array, "*batch E"]
    mode_after: Int[Array, "*batch E"]
    state: Float[Array, "*batch E d"]


class Trajectory(eqx.Module):
    """The result of `simulate`. Sample fields are (T,) or (N, T); samples after `t_end` are NaN.

    Every state component is an attribute by its name in `model.state_names` (`traj.rho`,
    `traj.phidot` for a `RollingSphere`, `traj.xdot` for a `RollingBall`); `x`, `y`, `z` are the
    centre's position, and every quantity of `model.observables` is an attribute (a model's own,
    such as a moving surface's `jacobi_integral`, by the model's method of that name).

    **Fields:** `model`, `t` (T,), `ys` (the samples in the model's state order, (..., T, d)),
    `status` (an `sj.Status` code per solve), `t_end` (the time reached), `num_steps`, `y_end`
    (the state at `t_end`), `stop_index` (which stop condition ended the solve, -1 for none)
    and `stop_reasons` (a sentence for each stop condition).
    """

    model: AbstractModel
    t: Float[Array, " T"]
    ys: Float[Array, "*batch T d"]
    status: Int[Array, "*batch"]
    t_end: Float[Array, "*batch"]
    num_steps: Int[Array, "*batch"]
    y_end: Float[Array, "*batch d"]
    stop_index: Int[Array, "*batch"]
    stop_reasons: tuple[str, ...] = eqx.field(static=True)
    record: dict = eqx.field(default_factory=dict)

    @classmethod
    def from_solve(
        cls, model: AbstractModel, ts: Array, out: SolveOutput, stop_reasons: tuple[str, ...]
    ) -> "Trajectory":
        """The trajectory of the kernel's output `out` at the sample times `ts`."""
        return cls(
            model, ts, out.samples, out.status, out.t_end, out.num_steps, out.y_end,
            out.stop_index, stop_reasons=stop_reasons, record=out.record,
        )  # fmt: skip

    def __getattr__(self, name: str) -> Array:
        # Only called when normal lookup fails: the model's state components by name.
        if name.startswith("_") or name == "model":
            raise AttributeError(name)
        names = self.model.state_names
        if name in names:
            return self.ys[..., names.index(name)]
        if name in self.model.observables:  # a model's own observable of one state
            return _of_each_state(self.model, name, self.ys)
        raise AttributeError(
            f"a Trajectory of {type(self.model).__name__} has no {name!r}; its state is "
            f"{', '.join(names)} and its observables are {', '.join(self.model.observables)}."
        )

    @property
    def position(self) -> Float[Array, "*batch T 3"]:
        """The centre (x, y, z) at each sample."""
        return _of_each_state(self.model, "position", self.ys)

    @property
    def contact(self) -> Float[Array, "*batch T 3"]:
        """The contact point (x, y, z) at each sample (the centre for point contact)."""
        return _of_each_state(self.model, "contact_point", self.ys)

    @property
    def polar(self) -> Float[Array, "*batch T 4"]:
        """(rho, rhodot, phi, phidot) of the contact point at each sample, for any model."""
        return _of_each_state(self.model, "polar_state", self.ys)

    @property
    def x(self) -> Array:
        return self.position[..., 0]

    @property
    def y(self) -> Array:
        return self.position[..., 1]

    @property
    def z(self) -> Array:
        return self.position[..., 2]

    @property
    def kinetic_energy(self) -> Array:
        return _of_each_state(self.model, "kinetic_energy", self.ys)

    @property
    def potential_energy(self) -> Array:
        return _of_each_state(self.model, "potential_energy", self.ys)

    @property
    def energy(self) -> Array:
        return _of_each_state(self.model, "energy", self.ys)

    @property
    def angular_momentum(self) -> Array:
        """L_z = m rho^2 phidot (eq. 19)."""
        return _of_each_state(self.model, "angular_momentum", self.ys)

    @property
    def normal_force(self) -> Array:
        """The physical normal force N = m (a.n + g n_z); negative means the sphere would leave."""
        return _of_each_state(self.model, "normal_force", self.ys)

    @property
    def normal_force_paper(self) -> Array:
        """The paper's eq. (61): m ((1 + k) a.n + g n_z)."""
        return _of_each_state(self.model, "normal_force_paper", self.ys)

    @property
    def friction_force(self) -> Array:
        """|f| = k m |a_t|, the static friction that rolling requires."""
        return _of_each_state(self.model, "friction_force", self.ys)

    @property
    def speed(self) -> Array:
        return _of_each_state(self.model, "speed", self.ys)

    def _recorded(self, name: str) -> Array:
        if name not in self.record:
            raise ValueError(
                f"{name} needs a model with contact modes (sj.ContactBall); a "
                f"{type(self.model).__name__} only rolls."
            )
        return self.record[name]

    @property
    def mode(self) -> Int[Array, "*batch T"]:
        """Each sample's `sj.Mode` code (ROLLING, SLIDING, FLYING; -1 past t_end)."""
        return self._recorded("mode")

    @property
    def energy_lost(self) -> Float[Array, "*batch T"]:
        """The work of sliding friction, impacts, drag and rolling resistance up to each
        sample: `energy + energy_lost` is constant."""
        return self._recorded("energy_lost")

    @property
    def contact_events(self) -> ContactEvents:
        """The transitions: `t` (NaN past the last), `kind` (an `sj.ContactEvent` code, -1 past
        the last), `mode_after` (an `sj.Mode` code) and `state` (the state after it)."""
        names = ("event_t", "event_kind", "event_mode", "event_state")
        return ContactEvents(*(self._recorded(name) for name in names))

    @property
    def batched(self) -> bool:
        return self.ys.ndim == 3

    def observables(self) -> dict[str, np.ndarray]:
        """`t` and every quantity of `model.observables` as NumPy arrays ((T,) or (N, T))."""
        sampled = {
            name: self.record[name] for name in ("mode", "energy_lost") if name in self.record
        }
        return (
            {"t": np.asarray(self.t)}
            | {name: np.asarray(getattr(self, name)) for name in self.model.observables}
            | {name: np.asarray(value) for name, value in sampled.items()}
        )

    def to_xarray(self):
        """The samples as an `xarray.Dataset` (dimension `t`, and `trajectory` for a batch), with
        units and descriptions as attributes, the status per solve, and the model's parameters
        (by path; a parameter of more than one dimension, a height map's, flattened in C order
        beside its `<path>.shape`) and the status message as attributes; a model with contact
        modes adds each sample's `mode` and `energy_lost`, and its transitions as the attributes
        `contact_events.t`, `.kind` and `.mode_after` (flattened beside `contact_events.shape`).
        `.to_dataframe()` gives pandas."""
        import xarray as xr

        from .._models.params import get_parameter, parameter_paths

        dims = ("trajectory", "t") if self.batched else ("t",)
        data = self.observables()
        variables = {
            name: (dims, data[name], {"units": units, "long_name": text})
            for name, (units, text) in self.model.observables.items()
        }
        per_solve = dims[:-1]
        if "mode" in self.record:
            variables["mode"] = (dims, np.asarray(self.mode, dtype=np.int8), MODE_ATTRS)
            lost = "work of friction, impacts, drag, resistance; energy + energy_lost is constant"
            variables["energy_lost"] = (
                dims,
                data["energy_lost"],
                {"units": "J", "long_name": lost},
            )
        variables["status"] = (per_solve, np.asarray(self.status, dtype=np.int32), STATUS_ATTRS)
        variables["t_end"] = (per_solve, np.asarray(self.t_end), {"units": "s"})
        variables["num_steps"] = (per_solve, np.asarray(self.num_steps, dtype=np.int32), {})
        attrs = {"model": type(self.model).__name__, "message": self.message}
        for path in parameter_paths(self.model):
            value = np.asarray(get_parameter(self.model, path), dtype=float)
            attrs[path] = value.ravel() if value.ndim > 1 else value  # netCDF: 1-D at most
            if value.ndim > 1:
                attrs[f"{path}.shape"] = np.asarray(value.shape, dtype=np.int64)
        if "mode" in self.record:  # the transitions, beside the samples (netCDF: 1-D at most)
            events = self.contact_events
            for name, value in (("t", events.t), ("kind", events.kind),
                                ("mode_after", events.mode_after)):  # fmt: skip
                attrs[f"contact_events.{name}"] = np.asarray(value).ravel()
            attrs["contact_events.shape"] = np.asarray(np.shape(events.t), dtype=np.int64)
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

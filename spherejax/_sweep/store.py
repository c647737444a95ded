"""SweepResult and its zarr store: per-trajectory summaries, written chunk by chunk.

Layout of a store (a zarr v3 group, readable by `xarray.open_zarr(store, consolidated=False)`):
the inputs `y0` (trajectory, state), `t` (time) and the group `params` (one array per parameter
path); the summaries `status`, `t_end`, `final`, `num_steps` and the model's own
(`AbstractModel.summaries`: `rho_min`, `rho_max`, `z_min`, `energy_drift`); `ys` (trajectory,
time, state) when trajectories were kept; and `done` (one flag per chunk). The group's attribute
`spherejax_sweep` is the manifest of inputs. For xarray, each swept input is also a root array
along `trajectory`, named by the model's state name with 0 (`rho0`, `phidot0`, `x0`) for a state
component that varies and by its path for a scalar parameter; the summaries name them as
coordinates (the CF `coordinates` attribute), and every array carries its `units`.
"""

import dataclasses
import os
import shutil
from pathlib import Path

import numpy as np
import zarr

from .._core.status import STATUS_ATTRS, Status

MANIFEST_KEY = "spherejax_sweep"
SOLVE_FIELDS = {
    "status": ("int8", ()),
    "t_end": ("float64", ()),
    "final": ("float64", ("state",)),
    "num_steps": ("int64", ()),
}
"""The fields of every sweep (the model adds its summaries, float64 per trajectory)."""


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """The summaries of a sweep, one row per initial state (NumPy arrays, the model's order;
    zarr arrays from `load(store, lazy=True)`).

    **Fields:** `y0` (N, d) and `params` (path -> (N, ...)) are the inputs; `status` (sj.Status
    codes), `t_end` (time reached), `final` (N, d) (state at t_end), `num_steps`; `summaries`,
    the model's own per row (`AbstractModel.summaries`), each also an attribute: for both
    models `rho_min`, `rho_max` (distance of the contact from the vertical axis), `z_min` (over
    the samples and the end state) and `energy_drift` (largest |E - E0| relative to
    T0 + |V0|); `t` (T,) and `ys` (N, T, d) when trajectories were kept.
    """

    y0: np.ndarray
    params: dict[str, np.ndarray]
    status: np.ndarray
    t_end: np.ndarray
    final: np.ndarray
    num_steps: np.ndarray
    summaries: dict[str, np.ndarray]
    t: np.ndarray | None = None
    ys: np.ndarray | None = None

    def __getattr__(self, name: str) -> np.ndarray:
        # Only called when normal lookup fails: the model's summaries by name.
        summaries = self.__dict__.get("summaries", {})
        if name in summaries:
            return summaries[name]
        raise AttributeError(f"a SweepResult has no {name!r}; its summaries are {list(summaries)}.")

    def __len__(self) -> int:
        return self.status.shape[0]

    def counts(self) -> dict[str, int]:
        """How many rows ended with each status, by name (statuses that occur only)."""
        codes, counts = np.unique(self.status, return_counts=True)
        return {Status(int(c)).name: int(n) for c, n in zip(codes, counts, strict=True)}

    def outcomes(self, model) -> np.ndarray:
        """What happened to each row physically (`sweep_outcomes`): "bound", "escapes",
        "falls in", "lifts off", ... (an array of strings)."""
        from .outcome import sweep_outcomes

        return sweep_outcomes(model, self)

    def outcome_counts(self, model) -> dict[str, int]:
        """How many rows had each outcome (see `outcomes`)."""
        labels, counts = np.unique(self.outcomes(model), return_counts=True)
        return {str(label): int(n) for label, n in zip(labels, counts, strict=True)}

    @classmethod
    def load(cls, store: str | os.PathLike, *, lazy: bool = False) -> "SweepResult":
        """Read a finished sweep back from its store (a ValueError if it is unfinished).

        `lazy=True` leaves every field in the store as a read-only zarr array: indexing one
        (`result.status[:1000]`, `np.asarray(result.rho_min)`) reads only the chunks it needs,
        so a store of millions of rows opens in constant memory.
        """
        group = SweepStore.existing(store, mode="r").group
        manifest = group.attrs[MANIFEST_KEY]
        if "summaries" not in manifest:  # format 3 and before: a fixed schema, no model name
            raise ValueError(
                f"the sweep in {store} was written by an older spherejax (store format "
                f"{manifest.get('format', 'unknown')}); run the sweep again to read it."
            )
        done = group["done"][:]
        if not done.all():
            raise ValueError(
                f"the sweep in {store} is unfinished ({int(done.sum())} of {done.size} chunks); "
                "run sj.sweep with the same inputs and store (resume=True) to finish it."
            )

        def read(array):
            return array if lazy else array[:]

        params = {name: read(array) for name, array in group["params"].arrays()}
        fields = {name: read(group[name]) for name in SOLVE_FIELDS}
        summaries = {name: read(group[name]) for name in manifest["summaries"]}
        ys = read(group["ys"]) if "ys" in group else None
        t = group["t"][:] if ys is not None else None
        return cls(y0=read(group["y0"]), params=params, **fields, summaries=summaries, t=t, ys=ys)


def swept_axes(y0s: np.ndarray, params: dict[str, np.ndarray], state_names) -> dict:
    """The inputs that vary over the rows, by coordinate name: `rho0`, ... for state components,
    the path for scalar parameters (vector parameters such as drag.coeffs stay in `params`)."""
    axes = {
        f"{name}0": y0s[:, i]
        for i, name in enumerate(state_names)
        if y0s.shape[0] > 1 and np.ptp(y0s[:, i]) > 0
    }
    return axes | {path: values for path, values in params.items() if values.ndim == 1}


PARAMETER_UNITS = {"surface.a": "m^(1-n)", "surface.h": "m", "surface.n": "1", "k": "1"}
PARAMETER_UNITS |= {"g": "m/s^2", "m": "kg", "mu_static": "1", "rolling_resistance": "1"}
PARAMETER_UNITS |= {"radius": "m", "surface.z": "m", "surface.b": "1/m"}


def _axis_units(name: str, manifest: dict) -> str:
    names = manifest["state_names"]
    if name.endswith("0") and name[:-1] in names:
        return manifest["state_units"][names.index(name[:-1])]
    return PARAMETER_UNITS.get(name, "")


class StoreMismatchError(ValueError):
    """A store that holds a sweep with other inputs; `differ` names the inputs that differ."""

    def __init__(self, message: str, differ: str):
        super().__init__(message)
        self.differ = differ


class NotResumableError(ValueError):
    """A store that cannot be resumed: a value of its sweep or of this one has no exact
    description, so the store cannot tell the two sweeps apart."""


def _check_resumable(path: Path, stored: dict, manifest: dict) -> None:
    """Raise `NotResumableError` where the stored sweep or this one is not resumable."""
    for sweep, reason in (("stored", stored.get("not_resumable")),
                          ("new", manifest.get("not_resumable"))):  # fmt: skip
        if reason is not None:
            raise NotResumableError(
                f"the store {path} cannot resume: in the {sweep} sweep, {reason}, so the "
                "store could not tell it from another sweep; pass resume=False to run it afresh."
            )


class SweepStore:
    """A sweep's zarr group: created atomically, checked against its manifest, written by chunk."""

    def __init__(self, group: zarr.Group):
        self.group = group

    @classmethod
    def existing(cls, path: str | os.PathLike, mode: str = "r+") -> "SweepStore":
        path = Path(path)
        if not (path / "zarr.json").is_file():
            raise ValueError(f"{path} is not a sweep store (no zarr.json there).")
        group = zarr.open_group(path, mode=mode)
        if MANIFEST_KEY not in group.attrs:
            raise ValueError(f"{path} is a zarr store but not a spherejax sweep.")
        return cls(group)

    @classmethod
    def open(cls, path, manifest: dict, y0s, params, ts, *, resume: bool) -> "SweepStore":
        """Resume the store at `path` if it holds this sweep, else create it from scratch.

        A store holding other inputs is refused unless `resume=False`, and so is one whose
        manifest (or `manifest`) says `not_resumable`: a value of its sweep has no exact
        description (`fingerprint`); a directory that is not a sweep store is never overwritten.
        """
        path = Path(path)
        if path.exists() and any(path.iterdir()):
            store = cls.existing(path)
            stored = dict(store.group.attrs[MANIFEST_KEY])
            if resume:
                _check_resumable(path, stored, manifest)
                if stored.get("inputs_sha256") != manifest["inputs_sha256"]:
                    differ = ", ".join(sorted(k for k in manifest if stored.get(k) != manifest[k]))
                    raise StoreMismatchError(
                        f"the store {path} holds a different sweep (differing: {differ}); use "
                        "another store, or resume=False to overwrite.",
                        differ,
                    )
                return store
        # Build in a sibling directory and rename, so a kill never leaves a half-made store.
        staging = path.with_name(path.name + ".creating")
        shutil.rmtree(staging, ignore_errors=True)
        group = zarr.open_group(staging, mode="w")
        cls._create_arrays(group, manifest, y0s, params, ts)
        group.attrs[MANIFEST_KEY] = manifest
        shutil.rmtree(path, ignore_errors=True)
        os.replace(staging, path)
        return cls(zarr.open_group(path, mode="r+"))

    @staticmethod
    def _create_arrays(group, manifest, y0s, params, ts) -> None:
        size, chunk = len(y0s), min(manifest["chunk_size"], len(y0s))
        rows = ("trajectory",)
        names, dim = manifest["state_names"], len(manifest["state_names"])
        state = ", ".join(manifest["state_units"]) + f" ({', '.join(names)})"
        units = {"t": "s", "t_end": "s", "final": state, "y0": state, "num_steps": "1"}
        units |= manifest["summaries"]

        def create(
            g, name, data=None, shape=None, dtype="float64", dims=rows, fill=np.nan, **attrs
        ):
            shape = data.shape if data is not None else shape
            chunks = (chunk, *shape[1:]) if dims[0] == "trajectory" else shape
            if name == "done":
                chunks = (1,)
            array = g.create_array(
                name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill,
                dimension_names=dims, attributes={"units": units.get(name, "1")} | attrs,
            )  # fmt: skip
            if data is not None:
                array[...] = data

        axes = swept_axes(y0s, params, names)
        coordinates = {"coordinates": " ".join(axes)} if axes else {}
        create(group, "y0", y0s, dims=(*rows, "state"))
        create(group, "t", ts, dims=("time",))
        for name, values in axes.items():
            create(group, name, values, units=_axis_units(name, manifest))
        sub = group.create_group("params")
        for path, values in params.items():
            extra = tuple(f"{path}_{i}" for i in range(values.ndim - 1))
            create(sub, path, values, dims=(*rows, *extra))
        summaries = {name: ("float64", ()) for name in manifest["summaries"]}
        for name, (dtype, dims) in (SOLVE_FIELDS | summaries).items():
            fill = -1 if dtype != "float64" else np.nan
            shape = (size, *(dim for _ in dims))
            attrs = coordinates | (STATUS_ATTRS if name == "status" else {})
            create(group, name, shape=shape, dtype=dtype, dims=(*rows, *dims), fill=fill, **attrs)
        if manifest["trajectories"]:
            dims = (*rows, "time", "state")
            create(group, "ys", shape=(size, len(ts), dim), dims=dims, **coordinates)
        num_chunks = -(-size // manifest["chunk_size"])
        create(group, "done", shape=(num_chunks,), dtype="bool", dims=("chunk",), fill=False)

    def done(self) -> np.ndarray:
        return self.group["done"][:]

    def write(self, index: int, rows: slice, fields: dict[str, np.ndarray]) -> None:
        """Write one chunk's rows (whole zarr chunks), then mark it done."""
        for name, values in fields.items():
            self.group[name][rows] = values
        self.group["done"][index] = True

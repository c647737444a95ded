"""A sweep's zarr store: per-trajectory summaries, written chunk by chunk (read back by
`SweepResult.load`).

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

import os
import shutil
from pathlib import Path

import numpy as np
import zarr

from .._core.status import STATUS_ATTRS
from .axes import axis_units, swept_axes

MANIFEST_KEY = "spherejax_sweep"
SOLVE_FIELDS = {
    "status": ("int8", ()),
    "t_end": ("float64", ()),
    "final": ("float64", ("state",)),
    "num_steps": ("int64", ()),
}
"""The fields of every sweep (the model adds its summaries, float64 per trajectory)."""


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
            create(group, name, values, units=axis_units(name, manifest))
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

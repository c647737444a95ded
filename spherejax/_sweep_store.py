"""SweepResult and its zarr store: per-trajectory summaries, written chunk by chunk.

Layout of a store (a zarr v3 group, readable by `xarray.open_zarr(store, consolidated=False)`):
the inputs `y0` (trajectory, state), `t` (time) and the group `params` (one array per parameter
path); the summaries `status`, `t_end`, `final`, `rho_min`, `rho_max`, `z_min`,
`energy_drift`, `num_steps`; `ys` (trajectory, time, state) when trajectories were kept; and
`done` (one flag per chunk). The group's attribute `spherejax_sweep` is the manifest of inputs.
"""

import dataclasses
import os
import shutil
from pathlib import Path

import numpy as np
import zarr

from ._status import Status

MANIFEST_KEY = "spherejax_sweep"
SUMMARIES = {
    "status": ("int8", ()),
    "t_end": ("float64", ()),
    "final": ("float64", ("state",)),
    "rho_min": ("float64", ()),
    "rho_max": ("float64", ()),
    "z_min": ("float64", ()),
    "energy_drift": ("float64", ()),
    "num_steps": ("int64", ()),
}


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """The summaries of a sweep, one row per initial state (NumPy arrays, paper order).

    **Fields:** `y0` (N, 4) and `params` (path -> (N, ...)) are the inputs; `status` (sj.Status
    codes), `t_end` (time reached), `final` (N, 4) (state at t_end), `rho_min`, `rho_max`,
    `z_min` (over the samples and the end state), `energy_drift` (largest |E - E0| relative to
    T0 + |V0|), `num_steps`; `t` (T,) and `ys` (N, T, 4) when trajectories were kept.
    """

    y0: np.ndarray
    params: dict[str, np.ndarray]
    status: np.ndarray
    t_end: np.ndarray
    final: np.ndarray
    rho_min: np.ndarray
    rho_max: np.ndarray
    z_min: np.ndarray
    energy_drift: np.ndarray
    num_steps: np.ndarray
    t: np.ndarray | None = None
    ys: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.status)

    def counts(self) -> dict[str, int]:
        """How many rows ended with each status, by name (statuses that occur only)."""
        codes, counts = np.unique(self.status, return_counts=True)
        return {Status(int(c)).name: int(n) for c, n in zip(codes, counts, strict=True)}

    @classmethod
    def load(cls, store: str | os.PathLike) -> "SweepResult":
        """Read a finished sweep back from its store (a ValueError if it is unfinished)."""
        group = SweepStore.existing(store, mode="r").group
        done = group["done"][:]
        if not done.all():
            raise ValueError(
                f"the sweep in {store} is unfinished ({int(done.sum())} of {done.size} chunks); "
                "run sj.sweep with the same inputs and store (resume=True) to finish it."
            )
        params = {name: array[:] for name, array in group["params"].arrays()}
        fields = {name: group[name][:] for name in SUMMARIES}
        ys = group["ys"][:] if "ys" in group else None
        t = group["t"][:] if ys is not None else None
        return cls(y0=group["y0"][:], params=params, t=t, ys=ys, **fields)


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

        A store holding other inputs is refused unless `resume=False`; a directory that is not
        a sweep store is never overwritten.
        """
        path = Path(path)
        if path.exists() and any(path.iterdir()):
            store = cls.existing(path)
            stored = dict(store.group.attrs[MANIFEST_KEY])
            if resume:
                if stored.get("inputs_sha256") != manifest["inputs_sha256"]:
                    differ = sorted(k for k in manifest if stored.get(k) != manifest[k])
                    raise ValueError(
                        f"the store {path} holds a different sweep (differing: "
                        f"{', '.join(differ)}); use another store, or resume=False to overwrite."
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

        def create(g, name, data=None, shape=None, dtype="float64", dims=rows, fill=np.nan):
            shape = data.shape if data is not None else shape
            chunks = (chunk, *shape[1:]) if dims[0] == "trajectory" else shape
            if name == "done":
                chunks = (1,)
            array = g.create_array(
                name, shape=shape, chunks=chunks, dtype=dtype, fill_value=fill,
                dimension_names=dims,
            )  # fmt: skip
            if data is not None:
                array[...] = data

        create(group, "y0", y0s, dims=(*rows, "state"))
        create(group, "t", ts, dims=("time",))
        sub = group.create_group("params")
        for path, values in params.items():
            extra = tuple(f"{path}_{i}" for i in range(values.ndim - 1))
            create(sub, path, values, dims=(*rows, *extra))
        for name, (dtype, dims) in SUMMARIES.items():
            fill = -1 if dtype != "float64" else np.nan
            shape = (size, *(4 for _ in dims))
            create(group, name, shape=shape, dtype=dtype, dims=(*rows, *dims), fill=fill)
        if manifest["trajectories"]:
            dims = (*rows, "time", "state")
            create(group, "ys", shape=(size, len(ts), 4), dims=dims)
        num_chunks = -(-size // manifest["chunk_size"])
        create(group, "done", shape=(num_chunks,), dtype="bool", dims=("chunk",), fill=False)

    def done(self) -> np.ndarray:
        return self.group["done"][:]

    def write(self, index: int, rows: slice, fields: dict[str, np.ndarray]) -> None:
        """Write one chunk's rows (whole zarr chunks), then mark it done."""
        for name, values in fields.items():
            self.group[name][rows] = values
        self.group["done"][index] = True

"""SweepResult: a sweep's summaries, one row per initial state, in memory or read from its store."""

import dataclasses
import os

import numpy as np

from .._core.status import Status
from .axes import field_units
from .outcome import sweep_outcomes
from .store import MANIFEST_KEY, SOLVE_FIELDS, SweepStore


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """The summaries of a sweep, one row per initial state (NumPy arrays, the model's order;
    zarr arrays from `load(store, lazy=True)`).

    **Fields:** `y0` (N, d) and `params` (path -> (N, ...)) are the inputs; `status` (sj.Status
    codes), `t_end` (time reached), `final` (N, d) (state at t_end), `num_steps`; `summaries`,
    the model's own per row (`AbstractModel.summaries`), each also an attribute: for both
    models `rho_min`, `rho_max` (distance of the contact from the vertical axis), `z_min` (over
    the samples and the end state) and `energy_drift` (largest |E - E0| relative to
    T0 + |V0|); `t` (T,) and `ys` (N, T, d) when trajectories were kept; `axes`, the inputs
    that vary over the rows by coordinate name (`swept_axes`: `rho0`, `ydot0`, `surface.a`,
    one value per row), and `units`, the units of those and of every summary by name.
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
    axes: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    units: dict[str, str] = dataclasses.field(default_factory=dict)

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
        names = group["status"].attrs.get("coordinates", "").split()
        axes = {name: read(group[name]) for name in names}
        units = field_units(axes, manifest)
        return cls(
            y0=read(group["y0"]), params=params, **fields, summaries=summaries, t=t, ys=ys,
            axes=axes, units=units,
        )  # fmt: skip

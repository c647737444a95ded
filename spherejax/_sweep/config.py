"""A sweep's configuration as one value: what `sweep` is called with, to save, load and run."""

import dataclasses
import inspect

import numpy as np

from .._models.abstract import AbstractModel
from .sweep import sweep

_POSITIONAL = ("model", "y0s", "t1", "params")


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """The inputs of one `sweep`: `model`, `y0s` (N, d), `t1`, `params` ({path: (N,) values})
    and `options` (`sweep`'s other keyword arguments: t0, num_points, rtol, atol, max_steps,
    events, chunk_size, store, ...). `sj.save` writes it as data; `run()` runs the sweep.

    **Arguments:** as the fields; `options` names must be `sweep`'s keyword arguments.
    """

    model: AbstractModel
    y0s: np.ndarray
    t1: float
    params: dict = dataclasses.field(default_factory=dict)
    options: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.model, AbstractModel):
            raise ValueError(f"SweepConfig needs an sj model, got {type(self.model).__name__}.")
        allowed = set(inspect.signature(sweep).parameters) - set(_POSITIONAL)
        unknown = sorted(set(self.options) - allowed)
        if unknown:
            raise ValueError(
                f"SweepConfig options {unknown} are not sweep's keyword arguments; allowed: "
                f"{sorted(allowed)}."
            )
        object.__setattr__(self, "y0s", np.asarray(self.y0s, dtype=float))
        object.__setattr__(self, "t1", float(self.t1))
        params = {str(k): np.asarray(v, dtype=float) for k, v in dict(self.params).items()}
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "options", dict(self.options))

    def run(self, **overrides):
        """`sweep(model, y0s, t1, params=params, **options, **overrides)`.

        **Returns:** the `SweepResult`.
        """
        options = {**self.options, **overrides}
        return sweep(self.model, self.y0s, self.t1, params=self.params or None, **options)

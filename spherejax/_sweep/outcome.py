"""What happened to each row of a sweep, in words: bound, escapes, falls in, lifts off, ...

A status says how a solve ended, and the model says what that stop means
(`AbstractModel.outcome_words`: a ball leaving a height map's domain does not "fall in"). A row
that reached t1 (SUCCESS) may be a bound orbit or one on its way out: for a frictionless model
in polar coordinates (`AbstractModel.polar`) the orbit's class comes from the effective
potential (`analysis.classify`, no integration); otherwise such a row only "reaches t1".
"""

import jax
import jax.numpy as jnp
import numpy as np

from .._analysis import orbits as analysis
from .._caching.trace_cache import persistent_jit
from .._core.status import Status
from .._models.abstract import AbstractModel
from .._models.params import with_parameters

MOTIONS = {
    analysis.Motion.BOUND: "bound",
    analysis.Motion.ESCAPES: "escapes",
    analysis.Motion.FALLS: "falls in",
    analysis.Motion.LIFTS_OFF: "lifts off",
}


def conservative(model) -> bool:
    """Whether the model conserves energy (no drag, no rolling resistance)."""
    return model.drag is None and model.rolling_resistance is None


@persistent_jit
def _motions(model: AbstractModel, params: dict, y0s: jax.Array) -> jax.Array:
    """`analysis.classify` of each row. Rows that reached t1 started from valid states, so
    classify's check of y0 (a host callback under vmap, which JAX's persistent cache refuses)
    is not needed."""
    return jax.vmap(lambda p, y: analysis.motion_code(with_parameters(model, p), y))(params, y0s)


def sweep_outcomes(model, result) -> np.ndarray:
    """One label per row of a `SweepResult` of `model`: the physical stop where the solve
    stopped early, else the orbit's class after t1 ("bound", "escapes", "falls in" or "lifts
    off") for a frictionless polar model and "reaches t1" otherwise.

    **Returns:** an array of strings, one per row.
    """
    status = np.asarray(result.status)
    labels = np.array(
        [model.outcome_words.get(Status(int(code)), "reaches t1") for code in status], object
    )
    reached = status == Status.SUCCESS
    if model.polar and conservative(model) and reached.any():
        rows = np.flatnonzero(reached)
        params = {path: values[rows] for path, values in result.params.items()}
        codes = _motions(model, params, jnp.asarray(result.y0[rows], dtype=float))
        labels[rows] = [MOTIONS[analysis.Motion(int(code))] for code in np.asarray(codes)]
    return labels.astype(str)

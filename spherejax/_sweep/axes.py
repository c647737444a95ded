"""A sweep's swept inputs, named as coordinates (`rho0`, `ydot0`, `surface.a`), and their units."""

import numpy as np


def swept_axes(y0s: np.ndarray, params: dict[str, np.ndarray], state_names) -> dict:
    """The inputs that vary over the rows, by coordinate name: `rho0`, ... for state components,
    the path for scalar parameters (vector parameters such as drag.coeffs stay in `params`)."""
    axes = {
        f"{name}0": y0s[:, i]
        for i, name in enumerate(state_names)
        if y0s.shape[0] > 1 and np.ptp(y0s[:, i]) > 0
    }
    return axes | {path: values for path, values in params.items() if values.ndim == 1}


def axis_units(name: str, manifest: dict) -> str:
    names = manifest["state_names"]
    if name.endswith("0") and name[:-1] in names:
        return manifest["state_units"][names.index(name[:-1])]
    return manifest.get("parameter_units", {}).get(name, "")


def field_units(axes: dict, manifest: dict) -> dict[str, str]:
    """The units of a sweep's swept `axes` (by coordinate name), its solve fields and its
    summaries, from its manifest (`state_names`, `state_units`, `summaries`,
    `parameter_units`: the model's own); "" where unknown."""
    units = {name: axis_units(name, manifest) for name in axes}
    return units | {"t_end": "s", "num_steps": "1"} | dict(manifest["summaries"])

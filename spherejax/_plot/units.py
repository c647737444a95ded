"""Axis labels with units: a swept name or a summary name as "name [unit]".

A sweep's coordinates are named as in its store (`rho0`, `ydot0` for a state component that
varies, the path `k`, `surface.a` for a parameter); a summary by its field name (`rho_max`,
`t_end`). Units come, in this order, from the caller (`units=`), from the sweep itself
(`SweepResult.units`: the model's own, its parameters' from `AbstractModel.parameter_units`), and
for state components and summaries from the tables below; a name with none reads `[?]`.
"""

import re

from .._models.rolling import SUMMARY_UNITS

STATE_SYMBOLS = {
    "rho": r"\rho",
    "rhodot": r"\dot\rho",
    "phi": r"\varphi",
    "phidot": r"\dot\varphi",
    "x": "x",
    "xdot": r"\dot x",
    "y": "y",
    "ydot": r"\dot y",
    "spin": "s",
    "surface_angle": r"\theta",
}
"""Mathtext symbols of the state components of the rolling models."""

STATE_UNITS = {"rho": "m", "rhodot": "m/s", "phi": "rad", "phidot": "rad/s", "x": "m"}
STATE_UNITS |= {"xdot": "m/s", "y": "m", "ydot": "m/s", "spin": "m/s", "surface_angle": "rad"}
"""The units of the state components, where a sweep does not carry its own."""

FIELD_NAMES = {
    "rho_min": r"$\rho_{min}$",
    "rho_max": r"$\rho_{max}$",
    "z_min": r"$z_{min}$",
    "t_end": r"$t_{end}$",
    "num_steps": "solver steps",
    "energy_drift": "energy drift",
}
"""How a summary reads on an axis or a colour bar."""

FIELD_UNITS = {"t_end": "s", "num_steps": "1"} | SUMMARY_UNITS
"""The units of the summaries, where a sweep does not carry its own."""


def unit_text(unit: str | None) -> str:
    """A unit as it is printed between brackets: powers raised ("m^(1-n)" -> m$^{1-n}$), and
    "?" for an unknown (None or empty) unit."""
    if not unit:
        return "?"
    return re.sub(r"\^\(?([-+0-9a-z]+)\)?", r"$^{\1}$", unit)


def display_name(name: str) -> str:
    """A coordinate's name on an axis: a state component's initial value as its symbol with a
    subscript 0 (`ydot0` -> $\\dot y_0$), any other name as it is."""
    if name.endswith("0") and name[:-1] in STATE_SYMBOLS:
        return f"${STATE_SYMBOLS[name[:-1]]}_0$"
    return FIELD_NAMES.get(name, name)


def known_unit(name: str) -> str | None:
    """The unit of a coordinate or summary name from the tables, or None if not known."""
    if name.endswith("0") and name[:-1] in STATE_UNITS:
        return STATE_UNITS[name[:-1]]
    return FIELD_UNITS.get(name)


def axis_label(name: str, *sources: dict | None) -> str:
    """`name [unit]`, the unit taken from the first of `sources` (mappings name -> unit, None
    skipped) that has a non-empty one, else from the tables, else `[?]`.

    **Arguments:** `name`, a coordinate or summary name; `sources`, e.g. the caller's `units=`
    and `SweepResult.units`.

    **Returns:** the label, e.g. "$\\dot y_0$ [m/s]", "surface.a [m$^{1-n}$]".
    """
    for source in sources:
        if source and source.get(name):
            return f"{display_name(name)} [{unit_text(source[name])}]"
    return f"{display_name(name)} [{unit_text(known_unit(name))}]"

"""TOML configuration files of the `spherejax` command, checked key by key.

Sections: [surface] a, h, n; [sphere] k, m, g, mu_static, rolling_resistance; [drag] coeffs;
[initial] rho, rhodot, phi, phidot; [run] t1, num_points, rtol, atol, max_steps; [sweep] store,
chunk_size, num_points, resume and [sweep.axes] (name = [values] or {start, stop, num}); [fit]
kind ("orbit" or "trajectory"), params, fit_y0, steps, method, [fit.target] semi_major_axis,
eccentricity, GM, periapsis_angle (orbit) or data (trajectory: a CSV of t, x, y[, z], relative
to the config file). Any unknown key, wrong type or invalid value raises ConfigError naming the
file, the key and what is allowed.
"""

import math
import pathlib
import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message is one line for the user."""


def _number(v):
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _positive_int(v):
    return isinstance(v, int) and not isinstance(v, bool) and v >= 1


def _numbers(v):
    return isinstance(v, list) and all(_number(x) for x in v)


def _strings(v):
    return isinstance(v, list) and all(isinstance(x, str) for x in v)


def _axis(v):
    if isinstance(v, dict):
        return set(v) == {"start", "stop", "num"} and _number(v["start"]) and _number(
            v["stop"]
        ) and _positive_int(v["num"])  # fmt: skip
    return _numbers(v) and len(v) > 0


NUMBER = (_number, "a finite number")
POSITIVE = (lambda v: _number(v) and v > 0, "a finite number > 0")
NONNEGATIVE = (lambda v: _number(v) and v >= 0, "a finite number >= 0")
COUNT = (_positive_int, "an integer >= 1")
SCHEMA = {
    "surface": {"a": NUMBER, "h": NUMBER, "n": NUMBER},
    "sphere": {
        "k": (lambda v: _number(v) and -1 < v, "a number > -1 (a sphere: 0 <= k <= 2/3)"),
        "m": POSITIVE,
        "g": NONNEGATIVE,
        "mu_static": NONNEGATIVE,
        "rolling_resistance": NONNEGATIVE,
    },
    "drag": {
        "coeffs": (
            lambda v: _numbers(v) and all(x >= 0 for x in v),
            "a list of finite numbers >= 0",
        )
    },
    "initial": {"rho": POSITIVE, "rhodot": NUMBER, "phi": NUMBER, "phidot": NUMBER},
    "run": {
        "t1": POSITIVE,
        "num_points": (lambda v: _positive_int(v) and v >= 2, "an integer >= 2"),
        "rtol": (lambda v: _number(v) and 0 < v < 1, "a number in (0, 1)"),
        "atol": POSITIVE,
        "max_steps": COUNT,
    },
    "sweep": {
        "store": (lambda v: isinstance(v, str) and v != "", "a path (string)"),
        "chunk_size": COUNT,
        "num_points": (lambda v: _positive_int(v) and v >= 2, "an integer >= 2"),
        "resume": (lambda v: isinstance(v, bool), "true or false"),
        "axes": (
            lambda v: isinstance(v, dict) and v and all(_axis(x) for x in v.values()),
            "a table of name = [values] or {start, stop, num}",
        ),
    },
    "fit": {
        "kind": (lambda v: v in ("orbit", "trajectory"), '"orbit" or "trajectory"'),
        "params": (_strings, 'a list of parameter paths such as ["surface.a"]'),
        "fit_y0": (lambda v: isinstance(v, bool) or _strings(v), "true, false or a list of names"),
        "steps": COUNT,
        "method": (lambda v: v in ("lm", "adam"), '"lm" or "adam"'),
        "data": (lambda v: isinstance(v, str), "a CSV path (string)"),
        "target": (
            lambda v: (
                isinstance(v, dict)
                and {"semi_major_axis", "eccentricity", "GM"} <= set(v)
                and set(v) <= {"semi_major_axis", "eccentricity", "GM", "periapsis_angle"}
                and all(_number(x) for x in v.values())
            ),
            "a table of numbers semi_major_axis, eccentricity, GM and optionally periapsis_angle",
        ),
    },
}
REQUIRED = {"surface": ("a",), "initial": ("rho", "phidot")}


def load(path: str | pathlib.Path) -> dict:
    """Read and check a configuration file; returns {section: {key: value}}."""
    path = pathlib.Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(f"{path}: not valid TOML ({error})") from None
    for section, table in data.items():
        if section not in SCHEMA:
            raise ConfigError(f"{path}: unknown section [{section}]; allowed: {', '.join(SCHEMA)}")
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: {section} must be a table [{section}]")
        for key, value in table.items():
            if key not in SCHEMA[section]:
                allowed = ", ".join(SCHEMA[section])
                raise ConfigError(f"{path}: unknown key {section}.{key}; allowed: {allowed}")
            check, allowed = SCHEMA[section][key]
            if not check(value):
                raise ConfigError(f"{path}: {section}.{key} = {value!r} must be {allowed}")
    for section, keys in REQUIRED.items():
        for key in keys:
            if key not in data.get(section, {}):
                raise ConfigError(f"{path}: missing {section}.{key}")
    data["_path"] = path
    return data


def model_and_state(config: dict):
    """The RollingSphere and y0 of a checked configuration (defaults as RollingSphere's)."""
    import jax.numpy as jnp

    from ._drag import PowerSeriesDrag
    from ._model import RollingSphere
    from ._surface import PowerSurface
    from ._types import STATE_NAMES

    surface = PowerSurface(**config.get("surface", {}))
    drag = config.get("drag", {}).get("coeffs")
    sphere = config.get("sphere", {})
    try:
        model = RollingSphere(surface, drag=PowerSeriesDrag(drag) if drag else None, **sphere)
    except ValueError as error:
        raise ConfigError(f"{config['_path']}: {error}") from None
    initial = config["initial"]
    y0 = [initial.get(name, 0.0) for name in STATE_NAMES]
    if not bool(model.valid_state(jnp.asarray(y0, dtype=float))):
        raise ConfigError(
            f"{config['_path']}: initial.rho = {y0[0]} is outside the surface's domain"
        )
    return model, y0


def load_observations(config: dict, name: str):
    """The observations of a trajectory fit: a CSV of t, x, y[, z] relative to the config file,
    read as numbers only. **Returns:** an array (T, 3 or 4)."""
    import numpy as np

    path = (config["_path"].parent / name).resolve()
    try:
        data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    except (OSError, ValueError) as error:
        raise ConfigError(f"{config['_path']}: fit.data: {error}") from None
    if data.shape[1] not in (3, 4) or not np.all(np.isfinite(data)):
        raise ConfigError(
            f"{config['_path']}: fit.data {name} must hold finite columns t, x, y[, z]"
        )
    return data

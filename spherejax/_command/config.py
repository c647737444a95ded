"""TOML configuration files of the `spherejax` command, checked key by key.

Sections: [surface] kind ("power", the paper's z = a (rho - h)^n in polar coordinates, by
default; "revolution", the same surface for a ball in (x, y); "paraboloid", z = (a x^2 + b
y^2)/2; "grid", a height map `file`: an NPZ with arrays x, y, z or a CSV of x, y, z rows), a, h,
n, b, file, and omega (the surface turns about the vertical axis at omega rad/s; not for
"power"); [sphere] k, m, g, mu_static, rolling_resistance, radius (not for "power"), rolling
("rubber" or "marble"), model ("rolling", or "contact": a ball that may slide, fly and bounce,
with mu_kinetic, restitution, landing_speed, max_events); [drag] coeffs; [initial] rho, rhodot,
phi, phidot ("power"), x, y, z, vx, vy, vz, wx, wy, wz ("contact") or x, xdot, y, ydot (the
others), spin (a marble's) and surface_angle (a turning surface's); [run] t1,
num_points, rtol, atol, max_steps; [sweep] store, chunk_size, num_points, resume and
[sweep.axes] (name = [values] or {start, stop, num}); [fit] kind ("orbit" or "trajectory"),
params, fit_y0, steps, method, [fit.target] semi_major_axis, eccentricity, GM, periapsis_angle
(orbit) or data (trajectory: a CSV of t, x, y[, z], relative to the config file). Any unknown
key, wrong type or invalid value raises ConfigError naming the file, the key and what is
allowed.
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


SURFACE_KINDS = ("power", "revolution", "paraboloid", "grid")
SURFACE_KEYS = {
    "power": "ahn",
    "revolution": ("a", "h", "n", "omega"),
    "paraboloid": ("a", "b", "omega"),
    "grid": ("file", "omega"),
}
NUMBER = (_number, "a finite number")
POSITIVE = (lambda v: _number(v) and v > 0, "a finite number > 0")
NONNEGATIVE = (lambda v: _number(v) and v >= 0, "a finite number >= 0")
COUNT = (_positive_int, "an integer >= 1")
SCHEMA = {
    "surface": {
        "kind": (lambda v: v in SURFACE_KINDS, " or ".join(f'"{k}"' for k in SURFACE_KINDS)),
        "a": NUMBER,
        "h": NUMBER,
        "n": NUMBER,
        "b": NUMBER,
        "file": (lambda v: isinstance(v, str) and v != "", "an NPZ or CSV path (string)"),
        "omega": NUMBER,
    },
    "sphere": {
        "k": (lambda v: _number(v) and -1 < v, "a number > -1 (a sphere: 0 <= k <= 2/3)"),
        "m": POSITIVE,
        "g": NONNEGATIVE,
        "mu_static": NONNEGATIVE,
        "rolling_resistance": NONNEGATIVE,
        "radius": NONNEGATIVE,
        "rolling": (lambda v: v in ("rubber", "marble"), '"rubber" or "marble"'),
        "model": (lambda v: v in ("rolling", "contact"), '"rolling" or "contact"'),
        "mu_kinetic": NONNEGATIVE,
        "restitution": (lambda v: _number(v) and 0 <= v <= 1, "a number in [0, 1]"),
        "landing_speed": NONNEGATIVE,
        "max_events": COUNT,
    },
    "drag": {
        "coeffs": (
            lambda v: _numbers(v) and all(x >= 0 for x in v),
            "a list of finite numbers >= 0",
        )
    },
    "initial": {
        "rho": POSITIVE,
        "rhodot": NUMBER,
        "phi": NUMBER,
        "phidot": NUMBER,
        **{name: NUMBER for name in ("x", "xdot", "y", "ydot", "spin", "surface_angle")},
        **{name: NUMBER for name in ("z", "vx", "vy", "vz", "wx", "wy", "wz")},
    },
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
REQUIRED = {"power": ("surface.a", "initial.rho", "initial.phidot"), "grid": ("surface.file",)}
REQUIRED["revolution"] = ("surface.a",)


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
    kind = data.get("surface", {}).get("kind", "power")
    for name in REQUIRED.get(kind, ()):
        section, key = name.split(".")
        if key not in data.get(section, {}):
            raise ConfigError(f"{path}: missing {name} (for [surface] kind = {kind!r})")
    _check_kind(path, data, kind)
    data["_path"] = path
    return data


def _check_kind(path, data: dict, kind: str) -> None:
    """The keys that only some surface kinds take."""
    allowed = set(SURFACE_KEYS[kind]) | {"kind"}
    for key in data.get("surface", {}):
        if key not in allowed:
            raise ConfigError(
                f"{path}: surface.{key} does not apply to [surface] kind = {kind!r}; it takes "
                f"{', '.join(sorted(allowed - {'kind'}))}"
            )
    polar = kind == "power"
    sphere = data.get("sphere", {})
    contact = sphere.get("model", "rolling") == "contact"
    _check_contact(path, sphere, contact, polar)
    if polar and "radius" in sphere:
        raise ConfigError(
            f'{path}: sphere.radius needs a ball model: set [surface] kind = "revolution" '
            '(the "power" kind is the paper\'s point contact)'
        )
    from .._models.contact_geometry import STATE_NAMES
    from .._models.rolling import state_names

    coordinates = ("rho", "rhodot", "phi", "phidot") if polar else ("x", "xdot", "y", "ydot")
    names = state_names(coordinates, sphere.get("rolling", "rubber"))
    names += ("surface_angle",) if "omega" in data.get("surface", {}) else ()
    names = STATE_NAMES if contact else names
    hints = {
        "spin": ' (a spin needs [sphere] rolling = "marble")',
        "surface_angle": " (a surface angle needs [surface] omega)",
    }
    for key in data.get("initial", {}):
        if key not in names:
            hint = hints.get(key, "")
            raise ConfigError(
                f"{path}: initial.{key} does not apply to [surface] kind = {kind!r}; its state "
                f"is {', '.join(names)}{hint}"
            )


CONTACT_KEYS = ("mu_kinetic", "restitution", "landing_speed", "max_events")
"""The [sphere] keys of `model = "contact"` alone."""


def _check_contact(path, sphere: dict, contact: bool, polar: bool) -> None:
    """A contact model needs a ball's surface and radius; its own keys need it."""
    if contact and polar:
        raise ConfigError(
            f'{path}: sphere.model = "contact" needs a ball\'s surface: set [surface] kind = '
            '"revolution", "paraboloid" or "grid"'
        )
    if contact and "radius" not in sphere:
        raise ConfigError(f'{path}: missing sphere.radius (for sphere.model = "contact")')
    for key in CONTACT_KEYS:
        if key in sphere and not contact:
            raise ConfigError(f'{path}: sphere.{key} needs sphere.model = "contact"')


def _surface(config: dict, kind: str):
    from .._surfaces.grid import GridSurface
    from .._surfaces.height_field import Paraboloid, Revolution
    from .._surfaces.profiles import PowerSurface
    from .._surfaces.rotating import Rotating

    table = {k: v for k, v in config.get("surface", {}).items() if k not in ("kind", "omega")}
    if kind == "power":
        return PowerSurface(**table)
    if kind == "revolution":
        surface = Revolution(PowerSurface(**table))
    elif kind == "paraboloid":
        surface = Paraboloid(**table)
    else:
        surface = GridSurface(*load_height_map(config, table["file"]))
    omega = config.get("surface", {}).get("omega")
    return surface if omega is None else Rotating(surface, omega)


def load_height_map(config: dict, name: str):
    """(x, y, z) of a height map, relative to the config file: an NPZ with arrays x (Nx,), y
    (Ny,), z (Nx, Ny) (no pickles), or a CSV of rows x, y, z covering a rectilinear grid."""
    import numpy as np

    path = (config["_path"].parent / name).resolve()
    where = f"{config['_path']}: surface.file {name}"
    try:
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                return tuple(np.asarray(data[key], dtype=float) for key in ("x", "y", "z"))
        rows = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    except KeyError as error:
        raise ConfigError(f"{where}: needs arrays x, y and z, missing {error}") from None
    except (OSError, ValueError) as error:
        raise ConfigError(f"{where}: {error}") from None
    if rows.shape[1] != 3:
        raise ConfigError(f"{where}: a CSV height map needs three columns x, y, z")
    x, y = np.unique(rows[:, 0]), np.unique(rows[:, 1])
    if x.size * y.size != len(rows):
        raise ConfigError(f"{where}: the rows do not cover a rectilinear grid of x and y once")
    z = np.full((x.size, y.size), np.nan)
    z[np.searchsorted(x, rows[:, 0]), np.searchsorted(y, rows[:, 1])] = rows[:, 2]
    return x, y, z


def model_and_state(config: dict):
    """The model and y0 of a checked configuration: a RollingSphere for [surface] kind "power",
    a ContactBall for [sphere] model = "contact", else a RollingBall (defaults as the
    models')."""
    import jax.numpy as jnp

    from .._models.ball import RollingBall
    from .._models.contact import ContactBall
    from .._models.drag import PowerSeriesDrag
    from .._models.polar import RollingSphere

    kind = config.get("surface", {}).get("kind", "power")
    drag = config.get("drag", {}).get("coeffs")
    sphere = dict(config.get("sphere", {}))
    cls = RollingSphere if kind == "power" else RollingBall
    cls = ContactBall if sphere.pop("model", "rolling") == "contact" else cls
    try:
        surface = _surface(config, kind)
        model = cls(surface, drag=PowerSeriesDrag(drag) if drag else None, **sphere)
    except ValueError as error:
        raise ConfigError(f"{config['_path']}: {error}") from None
    initial = config.get("initial", {})
    y0 = [initial.get(name, 0.0) for name in model.state_names]
    if not bool(model.valid_state(jnp.asarray(y0, dtype=float))):
        pairs = zip(model.state_names, y0, strict=True)
        where = ", ".join(f"{name} = {value}" for name, value in pairs)
        raise ConfigError(f"{config['_path']}: initial {where} is outside the surface's domain")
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

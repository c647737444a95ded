"""spherejax: a differentiable JAX toolkit for a sphere rolling without slipping on a surface.

The physics follows D. M. Marín Quiroz, "Motion of a rolling sphere on an azimuthally
symmetric surface", Rev. Mex. Fís. E (2019) 128–151 (see docs/paper.md): a small sphere rolls on
an axisymmetric surface z = f(rho) (point contact, no spin about the normal) under gravity,
optionally with air drag that is a power series in speed.

The names below are imported when first used (PEP 562), so that `import spherejax` loads neither
JAX nor equinox and `spherejax.runtime.start()` can set up the process before they load.
"""

import importlib
from importlib import metadata as _metadata

_SUBMODULES = ("analysis", "cases", "fit", "kepler", "runtime")
"""The public faces that are modules of this package."""

_NAMES = {
    "AbstractDrag": "._models.drag",
    "AbstractHeightField": "._surfaces.height_field",
    "AbstractModel": "._models.abstract",
    "AbstractSurface": "._surfaces.profiles",
    "Event": "._models.stops",
    "FunctionSurface": "._surfaces.profiles",
    "GridSurface": "._surfaces.grid",
    "HeightField": "._surfaces.height_field",
    "Paraboloid": "._surfaces.height_field",
    "PowerSeriesDrag": "._models.drag",
    "PowerSumSurface": "._surfaces.profiles",
    "PowerSurface": "._surfaces.profiles",
    "Revolution": "._surfaces.height_field",
    "Rotating": "._surfaces.rotating",
    "RollingBall": "._models.ball",
    "RollingSphere": "._models.polar",
    "SimulationError": "._solve.simulate",
    "SolveOptions": "._solve.kernel",
    "Status": "._core.status",
    "SweepResult": "._sweep.result",
    "Trajectory": "._solve.trajectory",
    "get_parameter": "._models.params",
    "guarded_power": "._surfaces.profiles",
    "parameter_paths": "._models.params",
    "simulate": "._solve.simulate",
    "simulate_to_end": "._solve.simulate",
    "sweep": "._sweep.sweep",
    "sweep_grid": "._sweep.sweep",
    "with_parameters": "._models.params",
    "save": "._persist.archive",
    "load": "._persist.archive",
    "SweepConfig": "._sweep.config",
}
"""Each public name that is not a module, and the module that defines it."""

__version__ = _metadata.version("spherejax")

__all__ = [
    "AbstractDrag",
    "AbstractHeightField",
    "AbstractModel",
    "AbstractSurface",
    "Event",
    "FunctionSurface",
    "GridSurface",
    "HeightField",
    "Paraboloid",
    "PowerSeriesDrag",
    "PowerSumSurface",
    "PowerSurface",
    "Revolution",
    "Rotating",
    "RollingBall",
    "RollingSphere",
    "SimulationError",
    "SolveOptions",
    "Status",
    "SweepConfig",
    "SweepResult",
    "Trajectory",
    "analysis",
    "cases",
    "fit",
    "get_parameter",
    "guarded_power",
    "kepler",
    "load",
    "parameter_paths",
    "runtime",
    "save",
    "simulate",
    "simulate_to_end",
    "sweep",
    "sweep_grid",
    "with_parameters",
]


def __getattr__(name: str):
    """Import a public name on first use, and keep it in the package's namespace."""
    if name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    elif name in _NAMES:
        value = getattr(importlib.import_module(_NAMES[name], __name__), name)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})

"""spherejax: a differentiable JAX toolkit for a sphere rolling without slipping on a surface.

The physics follows D. M. Marín Quiroz, "Motion of a rolling sphere on an azimuthally
symmetric surface", Rev. Mex. Fís. E (2019) 128–151 (see docs/paper.md): a small sphere rolls on
an axisymmetric surface z = f(rho) (point contact, no spin about the normal) under gravity,
optionally with air drag that is a power series in speed.

The names below are imported when first used (PEP 562), so that `import spherejax` loads neither
JAX nor equinox and `spherejax.runtime.start()` can set up the process before they load.
"""

import ast
import importlib
import pathlib
from importlib import metadata as _metadata
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # what static tools (type checkers, the docs' griffe) see; read by _lazy_names
    from . import analysis as analysis
    from . import cases as cases
    from . import fit as fit
    from . import kepler as kepler
    from . import runtime as runtime
    from ._core.modes import ContactEvent as ContactEvent
    from ._core.modes import Mode as Mode
    from ._core.status import Status as Status
    from ._models.abstract import AbstractModel as AbstractModel
    from ._models.ball import RollingBall as RollingBall
    from ._models.contact import ContactBall as ContactBall
    from ._models.drag import AbstractDrag as AbstractDrag
    from ._models.drag import PowerSeriesDrag as PowerSeriesDrag
    from ._models.params import get_parameter as get_parameter
    from ._models.params import parameter_paths as parameter_paths
    from ._models.params import with_parameters as with_parameters
    from ._models.polar import RollingSphere as RollingSphere
    from ._models.stops import Event as Event
    from ._persist.archive import load as load
    from ._persist.archive import save as save
    from ._solve.kernel import SolveOptions as SolveOptions
    from ._solve.simulate import SimulationError as SimulationError
    from ._solve.simulate import simulate as simulate
    from ._solve.simulate import simulate_to_end as simulate_to_end
    from ._solve.trajectory import Trajectory as Trajectory
    from ._surfaces.grid import GridSurface as GridSurface
    from ._surfaces.height_field import AbstractHeightField as AbstractHeightField
    from ._surfaces.height_field import HeightField as HeightField
    from ._surfaces.height_field import Paraboloid as Paraboloid
    from ._surfaces.height_field import Revolution as Revolution
    from ._surfaces.profiles import AbstractSurface as AbstractSurface
    from ._surfaces.profiles import FunctionSurface as FunctionSurface
    from ._surfaces.profiles import PowerSumSurface as PowerSumSurface
    from ._surfaces.profiles import PowerSurface as PowerSurface
    from ._surfaces.profiles import guarded_power as guarded_power
    from ._surfaces.rotating import Rotating as Rotating
    from ._sweep.config import SweepConfig as SweepConfig
    from ._sweep.result import SweepResult as SweepResult
    from ._sweep.sweep import sweep as sweep
    from ._sweep.sweep import sweep_grid as sweep_grid


def _lazy_names() -> dict[str, str]:
    """Each public name of the `TYPE_CHECKING` block above and the module that defines it
    ("." for the public faces that are this package's modules), read from this file, so that
    the names are written once (as `lazy_loader.attach_stub` reads a stub)."""
    tree = ast.parse(pathlib.Path(__file__).read_text())
    block = next(node for node in tree.body if isinstance(node, ast.If))
    return {
        alias.asname: "." * node.level + (node.module or "")
        for node in block.body
        for alias in node.names
    }


_NAMES = _lazy_names()
"""Each public name, and the module that defines it ("." for a submodule of this package)."""

__version__ = _metadata.version("spherejax")

__all__ = [
    "AbstractDrag",
    "AbstractHeightField",
    "AbstractModel",
    "AbstractSurface",
    "ContactBall",
    "ContactEvent",
    "Event",
    "FunctionSurface",
    "GridSurface",
    "HeightField",
    "Mode",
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
    if name not in _NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    if _NAMES[name] == ".":
        value = importlib.import_module(f".{name}", __name__)
    else:
        value = getattr(importlib.import_module(_NAMES[name], __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})

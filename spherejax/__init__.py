"""spherejax: a differentiable JAX toolkit for a sphere rolling without slipping on a surface.

The physics follows D. M. Marín Quiroz, "Motion of a rolling sphere on an azimuthally
symmetric surface", Rev. Mex. Fís. E (2019) 128–151 (see docs/paper.md): a small sphere rolls on
an axisymmetric surface z = f(rho) (point contact, no spin about the normal) under gravity,
optionally with air drag that is a power series in speed.
"""

from importlib import metadata as _metadata

from . import analysis as analysis
from . import cases as cases
from . import fit as fit
from . import kepler as kepler
from . import runtime as runtime
from ._abstract_model import AbstractModel as AbstractModel
from ._ball import RollingBall as RollingBall
from ._drag import AbstractDrag as AbstractDrag
from ._drag import PowerSeriesDrag as PowerSeriesDrag
from ._events import Event as Event
from ._grid_surface import GridSurface as GridSurface
from ._height_field import AbstractHeightField as AbstractHeightField
from ._height_field import HeightField as HeightField
from ._height_field import Paraboloid as Paraboloid
from ._height_field import Revolution as Revolution
from ._integrate import SimulationError as SimulationError
from ._integrate import simulate as simulate
from ._integrate import simulate_to_end as simulate_to_end
from ._model import RollingSphere as RollingSphere
from ._params import get_parameter as get_parameter
from ._params import parameter_paths as parameter_paths
from ._params import with_parameters as with_parameters
from ._rotating import Rotating as Rotating
from ._solve import SolveOptions as SolveOptions
from ._status import Status as Status
from ._surface import AbstractSurface as AbstractSurface
from ._surface import FunctionSurface as FunctionSurface
from ._surface import PowerSumSurface as PowerSumSurface
from ._surface import PowerSurface as PowerSurface
from ._surface import guarded_power as guarded_power
from ._sweep import sweep as sweep
from ._sweep import sweep_grid as sweep_grid
from ._sweep_store import SweepResult as SweepResult
from ._trajectory import Trajectory as Trajectory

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
    "SweepResult",
    "Trajectory",
    "analysis",
    "cases",
    "fit",
    "get_parameter",
    "guarded_power",
    "kepler",
    "parameter_paths",
    "runtime",
    "simulate",
    "simulate_to_end",
    "sweep",
    "sweep_grid",
    "with_parameters",
]

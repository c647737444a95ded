"""Inverse design and system identification through the differentiable simulator.

The implementation lives in `spherejax._fit`; this module re-exports it."""

from ._fit.comparison import ModelComparison as ModelComparison
from ._fit.comparison import compare_fits as compare_fits
from ._fit.orbit_fits import fit_closed_orbits as fit_closed_orbits
from ._fit.orbit_fits import fit_to_orbit as fit_to_orbit
from ._fit.result import DEGENERACY_CONDITION as DEGENERACY_CONDITION
from ._fit.result import FIT_TOLERANCES as FIT_TOLERANCES
from ._fit.result import FitResult as FitResult
from ._fit.trajectory_fit import fit_trajectory as fit_trajectory
from ._fit.verdict import FitVerdict as FitVerdict

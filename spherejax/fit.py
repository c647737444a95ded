"""Inverse design and system identification through the differentiable simulator.

The implementation lives in `spherejax._fit.fits`; this module re-exports it."""

from ._fit.fits import DEGENERACY_CONDITION as DEGENERACY_CONDITION
from ._fit.fits import FIT_TOLERANCES as FIT_TOLERANCES
from ._fit.fits import FitResult as FitResult
from ._fit.fits import ModelComparison as ModelComparison
from ._fit.fits import compare_fits as compare_fits
from ._fit.fits import fit_closed_orbits as fit_closed_orbits
from ._fit.fits import fit_to_orbit as fit_to_orbit
from ._fit.fits import fit_trajectory as fit_trajectory
from ._fit.verdict import FitVerdict as FitVerdict

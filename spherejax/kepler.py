"""The gravity well (Section 3.1): Kepler surfaces, orbital elements, and how Keplerian it is.

The implementation lives in `spherejax._analysis.kepler`; this module re-exports it."""

from ._analysis.kepler import KeplerOrbit as KeplerOrbit
from ._analysis.kepler import OrbitalElements as OrbitalElements
from ._analysis.kepler import kepler_criterion as kepler_criterion
from ._analysis.kepler import kepler_surface as kepler_surface
from ._analysis.kepler import keplerian_deviation as keplerian_deviation
from ._analysis.kepler import orbital_elements as orbital_elements
from ._analysis.kepler import phidot_for_periapsis as phidot_for_periapsis
from ._analysis.kepler import rhodot_bound_limit as rhodot_bound_limit
from ._analysis.kepler import well_deviation as well_deviation

"""Orbit analysis without integration: effective potential, turning points, periods, separatrices
and lift-off.

The implementation lives in `spherejax._analysis.orbits`; this module re-exports it."""

from ._analysis.orbits import Floquet as Floquet
from ._analysis.orbits import Motion as Motion
from ._analysis.orbits import Separatrices as Separatrices
from ._analysis.orbits import apsidal_angle as apsidal_angle
from ._analysis.orbits import circular_orbit_stable as circular_orbit_stable
from ._analysis.orbits import circular_phidot as circular_phidot
from ._analysis.orbits import classify as classify
from ._analysis.orbits import corotating_exponents as corotating_exponents
from ._analysis.orbits import corotating_matrix as corotating_matrix
from ._analysis.orbits import critical_phidot as critical_phidot
from ._analysis.orbits import effective_potential as effective_potential
from ._analysis.orbits import effective_potential_criterion as effective_potential_criterion
from ._analysis.orbits import floquet_multipliers as floquet_multipliers
from ._analysis.orbits import liftoff as liftoff
from ._analysis.orbits import measure_orbit as measure_orbit
from ._analysis.orbits import most_robust_rate as most_robust_rate
from ._analysis.orbits import radial_period as radial_period
from ._analysis.orbits import reduced_momentum_and_spin as reduced_momentum_and_spin
from ._analysis.orbits import separatrices as separatrices
from ._analysis.orbits import small_oscillation_apsidal_angle as small_oscillation_apsidal_angle
from ._analysis.orbits import stability_margins as stability_margins
from ._analysis.orbits import trap_edge as trap_edge
from ._analysis.orbits import trap_margin as trap_margin
from ._analysis.orbits import trap_windows as trap_windows
from ._analysis.orbits import turning_points as turning_points

"""The paper's special cases (Sections 2.2 and 4.2) and elliptic orbits (Section 3.1).

The implementation lives in `spherejax._models.cases`; this module re-exports it."""

from ._models.cases import DRAG_CASES as DRAG_CASES
from ._models.cases import ELLIPTIC_ORBITS as ELLIPTIC_ORBITS
from ._models.cases import SPECIAL_CASES as SPECIAL_CASES
from ._models.cases import Case as Case
from ._models.cases import elliptic_orbit as elliptic_orbit
from ._models.cases import elliptic_orbit_constants as elliptic_orbit_constants
from ._models.cases import special_case as special_case

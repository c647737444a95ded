"""Matplotlib figures: the paper's figure types, the effective potential, sweeps, fits, animations.

The implementation lives in `spherejax._plot` (figures, contact, sweep_map, animation, units);
this module re-exports it."""

from ._plot.animation import animate as animate
from ._plot.contact import contact_modes as contact_modes
from ._plot.figures import STATE_LABELS as STATE_LABELS
from ._plot.figures import coordinates as coordinates
from ._plot.figures import effective_potential as effective_potential
from ._plot.figures import energies as energies
from ._plot.figures import fit_diagnostics as fit_diagnostics
from ._plot.figures import keplerian_deviation as keplerian_deviation
from ._plot.figures import normal_force as normal_force
from ._plot.figures import orbit_xy as orbit_xy
from ._plot.figures import status_line as status_line
from ._plot.figures import trajectory_3d as trajectory_3d
from ._plot.sweep_map import sweep_fields as sweep_fields
from ._plot.sweep_map import sweep_map as sweep_map
from ._plot.units import axis_label as axis_label

"""The conditions that stop a solve: where the model stops applying, and user events.

Each stop is a smooth function of (t, y, model) that is positive while the solve may go on; the
solve ends where it crosses zero, located by diffrax's event root finding. Its status and a
sentence naming the reason go into the Trajectory.
"""

from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax.numpy as jnp

from ._model import RollingSphere
from ._status import Status
from ._types import Scalar, State

MAX_SLOPE = 1e4
"""|f'| at which a solve stops with SINGULAR.

On a surface with n < 0 (or a fractional n < 1) the slope diverges at rho = h: the sphere spirals
in only asymptotically, with z -> -inf, while the forces grow without bound and the relative
precision of rho - h in float64 runs out (at |f'| ~ 1e8 on surface 6 the step size collapses). At
|f'| = 1e6 the surface is vertical to 1e-6 rad: the sphere is falling down a wall, and no later
sample would carry information. For the gravity well z = -GM/(g rho) this is rho = sqrt(GM/g) 1e-3.
"""

Event = Callable[[Scalar, State, RollingSphere], Scalar]
"""A user event `event(t, y, model) -> float`: the solve stops where it changes sign."""


class Stop(NamedTuple):
    """A stopping condition: positive while the solve may go on."""

    condition: Event
    status: Status
    reason: str


def _steepness(t, y, model: RollingSphere):
    slope = jnp.abs(model.surface.slope(y[0]))
    return jnp.log(MAX_SLOPE) - jnp.log(jnp.maximum(slope, 1e-300))


def _axis(t, y, model: RollingSphere):
    return y[0]


def _domain_edge(t, y, model: RollingSphere):
    return model.surface.domain_margin(y[0])


VALIDITY_STOPS = (
    Stop(
        _steepness,
        Status.SINGULAR,
        f"the surface's slope passed {MAX_SLOPE:.0e}: the sphere fell into its singular centre",
    ),
    Stop(_axis, Status.SINGULAR, "the sphere reached the symmetry axis rho = 0"),
    Stop(_domain_edge, Status.SINGULAR, "the sphere reached the edge of the surface's domain"),
)


def all_stops(events: Sequence[Event]) -> tuple[Stop, ...]:
    """The validity stops followed by the user's events (status EVENT)."""
    user = tuple(
        Stop(event, Status.EVENT, f"user event {i} changed sign") for i, event in enumerate(events)
    )
    return VALIDITY_STOPS + user


def reasons(events: Sequence[Event]) -> tuple[str, ...]:
    """The sentence of each stop, indexed like `all_stops(events)`."""
    return tuple(stop.reason for stop in all_stops(events))

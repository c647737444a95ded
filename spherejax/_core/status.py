"""Status codes of a solve and the sentences that explain them."""

import enum


class Status(enum.IntEnum):
    """Why a solve stopped. The values are fixed: they are stored on disk, never renumber them."""

    SUCCESS = 0
    LIFTOFF = 1
    SLIP = 2
    SINGULAR = 3
    MAX_STEPS = 4
    NONFINITE = 5
    EVENT = 6
    INVALID_INPUT = 7
    EVENT_NOT_LOCATED = 8
    BALL_DOES_NOT_FIT = 9
    MAX_EVENTS = 10

    @property
    def message(self) -> str:
        """A sentence saying what this status means and what to do about it."""
        return _MESSAGES[self]


_MESSAGES = {
    Status.SUCCESS: "The solve reached t1.",
    Status.LIFTOFF: (
        "The sphere leaves the surface (N < 0 violates eq. 62): the rolling model no longer "
        "applies after t_end."
    ),
    Status.SLIP: (
        "The sphere starts to slip: rolling without slipping no longer applies after t_end."
    ),
    Status.SINGULAR: (
        "The model stops applying at a singular point or the edge of the surface's domain."
    ),
    Status.MAX_STEPS: (
        "The solver took max_steps steps before reaching t1; the state is that of an earlier "
        "time. Increase max_steps or loosen rtol/atol."
    ),
    Status.NONFINITE: (
        "The solve could not go on: its step size collapsed below dtmin, or its state stopped "
        "being finite; the state is the last finite one."
    ),
    Status.EVENT: "A user-supplied event stopped the solve.",
    Status.INVALID_INPUT: (
        "The initial state is not finite or lies off the surface's domain (rho must be > 0 "
        "and inside the surface's domain); nothing was integrated."
    ),
    Status.EVENT_NOT_LOCATED: (
        "A stop condition changed sign within the last step, but the root finder did not "
        "locate where; t_end and the state are the root finder's last estimate."
    ),
    Status.BALL_DOES_NOT_FIT: (
        "The ball no longer fits the surface: its radius reached the radius of curvature of a "
        "concave part, so it would touch at two points and single-contact rolling no longer "
        "applies after t_end. Use a smaller radius or a gentler surface."
    ),
    Status.MAX_EVENTS: (
        "The ball had max_events contact events (lift-offs, impacts, slips, grips) before t1; "
        "t_end is the last one's time. Raise max_events, or a landing_speed that ends a series "
        "of bounces sooner."
    ),
}

STATUS_ATTRS = {
    "long_name": "sj.Status code of the solve",
    "flag_values": [int(status) for status in Status],
    "flag_meanings": " ".join(status.name for status in Status),
}
"""CF-style attributes that name the status codes, for stored or exported statuses."""

NUMERICAL_FAILURES = frozenset({Status.MAX_STEPS, Status.NONFINITE, Status.EVENT_NOT_LOCATED})
"""Statuses that mean the solver gave up, as opposed to a physical stop or a success."""

OUTCOME_WORDS = {
    Status.LIFTOFF: "lifts off",
    Status.SLIP: "slips",
    Status.SINGULAR: "falls in",
    Status.EVENT: "stopped by an event",
    Status.BALL_DOES_NOT_FIT: "no longer fits",
    Status.INVALID_INPUT: "invalid input",
    Status.MAX_EVENTS: "ran out of contact events",
} | {status: "solver gave up" for status in NUMERICAL_FAILURES}
"""What a stop means physically, in words, for titles and sweep summaries (SUCCESS has none:
a row that reached t1 is bound, escaping or only "reaches t1")."""

"""The contact modes of a ball that may slide, fly and bounce, and the events between them."""

import enum


class Mode(enum.IntEnum):
    """How a `ContactBall` touches the surface at a sample. The values are stored on disk:
    never renumber them."""

    ROLLING = 0
    SLIDING = 1
    FLYING = 2


class ContactEvent(enum.IntEnum):
    """A transition between modes (`Trajectory.contact_events`); -1 pads a record. The values
    are stored on disk: never renumber them."""

    LIFTOFF = 0
    IMPACT = 1
    SLIP = 2
    GRIP = 3


MODE_ATTRS = {
    "long_name": "sj.Mode of the contact at the sample",
    "flag_values": [int(mode) for mode in Mode],
    "flag_meanings": " ".join(mode.name for mode in Mode),
}
"""CF-style attributes that name the mode codes in an export."""

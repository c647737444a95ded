"""One segment of a `ContactBall`'s solve: its motion in one mode, until a transition.

`ContactSegment` is what the solve kernel integrates between two transitions: the packed state
of `contact_geometry` (rolling, sliding or flying coordinates), its vector field, its natural
scales and its stops. The transition stops come first (`contact_mechanics.TRANSITIONS`' order),
then the ball's validity stops. Each stop holds only in its modes (1 elsewhere), and each mode's
equations are evaluated at a safe state of that mode where the segment is in another, so that a
batch whose rows are in different modes shares one program and no derivative meets a NaN.

A mode's equations are evaluated only where some element of the batch is in it (`present`, the
same for the whole batch, so that `lax.cond` runs one branch for all of it): a batch whose rows
all roll costs a rolling step, not the three modes' steps.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._core.checks import safe_sqrt
from .._core.modes import Mode
from .._core.status import Status
from .._core.types import Array, Scalar
from . import contact_mechanics as laws
from .contact_geometry import LOST, contact_rates, gap, lab_of, length_and_speed, packed
from .stops import BALL_VALIDITY_STOPS, Stop

SHIFT = 1e-11
"""A grip and an impact fire this far (of the speed and length scales) past their zero, so that
a segment that starts at the zero (a slip from rest, a rebound from the surface) still watches
it; the event time moves by about SHIFT of the time scale."""


class ContactSegment(eqx.Module):
    """A `ContactBall` in one mode, for the solve kernel (the members `SolveSetup` uses).

    **Fields:** `model` (the ContactBall), `mode`, `anchor` (the slip direction at the start),
    `safe` (3, SOLVER_DIM): the start packed in each mode, `scales`: the packed state's scales,
    `present` (3,): whether some element of the batch is in each mode (by default, the
    segment's own mode).
    """

    model: eqx.Module
    mode: Array
    anchor: Array
    safe: Array
    scales: Array
    present: Array

    def __init__(self, model, mode, u: Array, anchor: Array, present: Array | None = None):
        ball = model.rolling_ball
        self.model, self.mode, self.anchor = model, jnp.asarray(mode), anchor
        self.present = jnp.arange(len(Mode)) == self.mode if present is None else present
        lab = lab_of(ball, u, mode)
        centre, velocity, spin = lab
        p = gap(ball, centre)[1]
        qdot = contact_rates(ball, p, velocity)
        self.safe = jnp.stack([packed(ball, m, p, qdot, lab, u[LOST]) for m in Mode])
        self.scales = jax.lax.stop_gradient(_scales(model, lab, self.mode))

    def in_mode(self, u: Array, mode: Mode) -> Array:
        """u where the segment is in `mode`, else the start packed in that mode."""
        return jnp.where(self.mode == mode, u, self.safe[mode])

    def where_present(self, mode: Mode, compute, absent: Array) -> Array:
        """compute() where some live element of the batch is in `mode`, else `absent` (no live
        element reads it), without computing it."""
        return jax.lax.cond(self.present[mode], compute, lambda: absent)

    def prepared(self) -> "ContactSegment":
        return eqx.tree_at(lambda s: s.model, self, self.model.prepared())

    def natural_scales(self, u: Array) -> Array:
        return self.scales

    def length_scale(self, scales: Array) -> Scalar:
        return scales[0]

    def vector_field(self, t, u: Array, args=None) -> Array:
        """d/dt of the packed state in the segment's mode."""
        model, zeros = self.model, jnp.zeros_like(u)
        rolling = self.where_present(
            Mode.ROLLING, lambda: laws.rolling_field(model, self.in_mode(u, Mode.ROLLING)), zeros
        )
        sliding = self.where_present(Mode.SLIDING, lambda: laws.sliding_field(
            model, self.in_mode(u, Mode.SLIDING), self.anchor), zeros)  # fmt: skip
        flying = self.where_present(
            Mode.FLYING, lambda: laws.flying_field(model, self.in_mode(u, Mode.FLYING)), zeros
        )
        return jnp.select([self.mode == Mode.ROLLING, self.mode == Mode.SLIDING],
                          [rolling, sliding], flying)  # fmt: skip

    def stops(self) -> tuple:
        return laws_stops(self.model) + BALL_VALIDITY_STOPS

    # -- the conditions ---------------------------------------------------------------------

    def normal_force(self, u: Array) -> Scalar:
        model, one = self.model, jnp.ones((), u.dtype)

        def on_rolling():
            state = laws.rolling_state(model, self.in_mode(u, Mode.ROLLING))
            return model.rolling_ball.normal_force(state)

        def on_sliding():
            return laws.sliding_parts(model, self.in_mode(u, Mode.SLIDING), self.anchor)[0]

        rolling = self.where_present(Mode.ROLLING, on_rolling, one)
        sliding = self.where_present(Mode.SLIDING, on_sliding, one)
        return _by_mode(self.mode, rolling, sliding, 1.0)

    def grip_margin(self, u: Array) -> Scalar:
        def margin():
            sliding = self.in_mode(u, Mode.SLIDING)
            slip = laws.sliding_parts(self.model, sliding, self.anchor)[3]
            return slip @ self.anchor + SHIFT * self.scales[1]

        margin = self.where_present(Mode.SLIDING, margin, jnp.ones((), u.dtype))
        return _by_mode(self.mode, 1.0, margin, 1.0)

    def impact_margin(self, u: Array) -> Scalar:
        def margin():
            distance = gap(self.model.rolling_ball, self.in_mode(u, Mode.FLYING)[0:3])[0]
            return distance + SHIFT * self.scales[0]

        margin = self.where_present(Mode.FLYING, margin, jnp.ones((), u.dtype))
        return _by_mode(self.mode, 1.0, 1.0, margin)

    def slip_margin(self, u: Array) -> Scalar:
        def margin():
            forces = laws.contact_forces(self.model, self.in_mode(u, Mode.ROLLING))
            return self.model.mu_static * forces[0] - safe_sqrt(forces[1] @ forces[1])

        margin = self.where_present(Mode.ROLLING, margin, jnp.ones((), u.dtype))
        # A point mass (k = 0) needs no friction: its margin mu_s N would only meet lift-off.
        margin = jnp.where(self.model.k > 0, margin, 1.0)
        return _by_mode(self.mode, margin, 1.0, 1.0)

    def _surface_point(self, u: Array) -> Array:
        """The contact point (x, y), or the point below the centre in flight."""
        return jnp.where(self.mode == Mode.FLYING, u[0:2], u[0:4:2])

    def domain_margin(self, u: Array) -> Scalar:
        point = self._surface_point(u)
        return self.model.surface.domain_margin(point[0], point[1])

    def steepness(self, u: Array) -> Scalar:
        point = self._surface_point(u)
        return safe_sqrt(jnp.sum(self.model.surface.gradient(point[0], point[1]) ** 2))

    def fit_margin(self, u: Array) -> Scalar:
        def margin():
            contact = self.in_mode(u, Mode.ROLLING)
            return self.model.rolling_ball.fit_margin(laws.rolling_state(self.model, contact))

        in_contact = self.present[Mode.ROLLING] | self.present[Mode.SLIDING]
        margin = jax.lax.cond(in_contact, margin, lambda: jnp.ones((), u.dtype))
        return jnp.where(self.mode == Mode.FLYING, 1.0, margin)


def _by_mode(mode, rolling, sliding, flying):
    return jnp.where(
        mode == Mode.ROLLING, rolling, jnp.where(mode == Mode.SLIDING, sliding, flying)
    )


def _scales(model, lab: tuple, mode) -> Array:
    """The packed state's scales: L the centre's distance from the vertical axis (at least the
    radius), V the largest of the speeds and sqrt(g L), E = m V^2 + m g (L + |z|)."""
    length, speed = length_and_speed(model, lab)
    work = model.m * speed**2 + model.m * model.g * (length + jnp.abs(lab[0][2]))
    length, speed, one = (jnp.full(3, v) for v in (length, speed, 1.0))
    contact = jnp.concatenate([length[:1], speed[:1], length[:1], speed[:1]])
    rolling = jnp.concatenate([contact, speed[:1], one, one[:1]])
    sliding = jnp.concatenate([contact, speed, one[:2]])
    flying = jnp.concatenate([length, speed, speed])
    body = _by_mode(mode, rolling, sliding, flying)
    return jnp.append(body, work)


def _liftoff(t, u, segment: ContactSegment):
    return segment.normal_force(u)


def _grip(t, u, segment: ContactSegment):
    return segment.grip_margin(u)


def _impact(t, u, segment: ContactSegment):
    return segment.impact_margin(u)


def _slip(t, u, segment: ContactSegment):
    return segment.slip_margin(u)


# The transition stops' statuses are never a solve's: the segment loop goes on past them.
TRANSITION_STOPS = (
    Stop(_liftoff, Status.LIFTOFF, "the normal force reached zero: the ball lifts off"),
    Stop(_grip, Status.SLIP, "the slip velocity reached zero: the ball grips"),
    Stop(_impact, Status.SUCCESS, "the ball reached the surface"),
    Stop(_slip, Status.SLIP, "the friction rolling needs reached mu_static N: the ball slips"),
)
"""In `contact_mechanics`' order: lift-off, grip, impact, slip."""


def laws_stops(model) -> tuple[Stop, ...]:
    """The transition stops of a segment: slip only with a finite mu_static."""
    return TRANSITION_STOPS if model.mu_static is not None else TRANSITION_STOPS[:3]

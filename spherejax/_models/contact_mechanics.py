"""The contact laws of a `ContactBall`: each mode's equations of motion, the impact's impulses,
and the maps across its transitions (derived in docs/contact-modes.md).

Every function takes the `ContactBall` and works on the packed states of `contact_geometry`.
Rolling is `RollingBall`'s own vector field (`ContactBall.rolling_ball`); sliding applies the
kinetic friction -mu_k N u at the contact point; flight is free fall with a constant spin. Drag
acts at the centre in every mode, and rolling resistance (a force -mu_rr N v / |v|) in contact.
"""

import jax
import jax.numpy as jnp

from .._core.checks import safe_sqrt
from .._core.modes import ContactEvent, Mode
from .._core.types import Array, Scalar
from . import rolling as _rolling
from .contact_geometry import (
    LOST,
    contact_rates,
    energy,
    gap,
    lab_of,
    packed,
    slip_velocity,
    speed_scale,
    unit,
)

SLIP_FLOOR = 1e-10
"""Below this |v_s| (of the speed scale) a sliding ball slips along its segment's direction."""
GRIP_RESIDUAL = 1e-7
"""A grip whose slip is above this (of the speed scale) is a slip that turned: the segment goes
on in the new direction."""
ENTRY_TOLERANCE = 1e-9
"""A slip (of the speed scale) or a gap (of the radius) this small is none at a contact's entry."""
NO_EVENT = -1


def kinetic(model) -> Scalar:
    """mu_kinetic, 0 under unbounded friction (where a ball never slides)."""
    return jnp.asarray(0.0) if model.mu_kinetic is None else model.mu_kinetic


def gravity(model) -> Array:
    return jnp.stack([0.0, 0.0, -model.g])


def rolling_state(model, u: Array) -> Array:
    """The `RollingBall` state within a packed rolling state."""
    return u[: len(model.rolling_ball.state_names)]


def contact_damping(model, q: Array, qdot: Array) -> Scalar:
    """|F| / |v| of drag and rolling resistance on a ball in contact (0 without either)."""
    damping = _rolling.damping(model.rolling_ball, q, qdot)
    return jnp.asarray(0.0) if damping is None else damping


def flying_damping(model, velocity: Array) -> Scalar:
    """|F| / |v| of the drag on a ball in flight (0 without drag)."""
    if model.drag is None:
        return jnp.asarray(0.0)
    return model.drag.damping(safe_sqrt(velocity @ velocity))


def rolling_field(model, u: Array) -> Array:
    """d/dt of a packed rolling state: `RollingBall`'s equations of motion, and the power of
    drag and rolling resistance in the lost slot."""
    ball = model.rolling_ball
    rate = ball.vector_field(0.0, rolling_state(model, u))
    q, qdot = u[0:4:2], u[1:4:2]
    lost = contact_damping(model, q, qdot) * ball.speed_squared(q, qdot)
    padding = jnp.zeros(u.shape[0] - rate.shape[0] - 1)
    return jnp.concatenate([rate, padding, jnp.stack([lost])])


def sliding_parts(model, u: Array, anchor: Array):
    """(N, a, the slip velocity, its direction) of a packed sliding state: the normal row of
    Newton gives N = m (n.h + g n_z), h the centre's acceleration at qddot = 0."""
    ball = model.rolling_ball
    q, qdot = u[0:4:2], u[1:4:2]
    _, velocity = jax.jvp(ball.centre, (q,), (qdot,))
    normal = ball.normal(q)
    curvature = _rolling.curvature_acceleration(ball, q, qdot)
    normal_force = model.m * (normal @ curvature + model.g * normal[2])
    slip = slip_velocity(velocity, u[4:7], normal)
    floor = SLIP_FLOOR * speed_scale(model, velocity, u[4:7])
    direction = jnp.where(safe_sqrt(slip @ slip) > floor, unit(slip, anchor), anchor)
    accel = gravity(model) + normal_force / model.m * (normal - kinetic(model) * direction)
    accel = accel - contact_damping(model, q, qdot) * velocity / model.m
    return normal_force, accel, curvature, slip, direction


def sliding_field(model, u: Array, anchor: Array) -> Array:
    """d/dt of a packed sliding state: qddot from J qddot = a - h (tangential), the spin's
    rate mu_k N n x u / (k m), and the power of the friction, mu_k N |v_s|, and of drag and
    rolling resistance."""
    ball = model.rolling_ball
    q, qdot = u[0:4:2], u[1:4:2]
    normal_force, accel, curvature, slip, direction = sliding_parts(model, u, anchor)
    jacobian = jax.jacfwd(ball.centre)(q)
    qddot = jnp.linalg.solve(jacobian.T @ jacobian, jacobian.T @ (accel - curvature))
    k = jnp.where(model.k > 0, model.k, 1.0)  # a point mass (k = 0) never slides
    friction = kinetic(model) * normal_force
    spin_rate = friction * jnp.cross(ball.normal(q), direction) / (k * model.m)
    parts = [qdot[0], qddot[0], qdot[1], qddot[1]]
    resisted = contact_damping(model, q, qdot) * ball.speed_squared(q, qdot)
    lost = friction * safe_sqrt(slip @ slip) + resisted
    return jnp.concatenate([jnp.stack(parts), spin_rate, jnp.zeros(2), jnp.stack([lost])])


def flying_field(model, u: Array) -> Array:
    """d/dt of a packed flying state: gravity and drag on the centre, a constant spin, and the
    drag's power in the lost slot."""
    velocity = u[3:6]
    damping = flying_damping(model, velocity)
    accel = gravity(model) - damping * velocity / model.m
    lost = damping * (velocity @ velocity)
    return jnp.concatenate([velocity, accel, jnp.zeros(3), jnp.stack([lost])])


def impulse(model, lab: tuple, normal: Array, force_stick=False) -> tuple:
    """The lab state after an impact's impulse at the contact point -r n: Newton's restitution
    J_n = m (1 + e) |v_n| and a Coulomb tangential impulse, sticking where k m |v_t| / (1 + k)
    <= mu_s J_n (always with unbounded friction, or `force_stick`).

    **Returns:** the lab state (centre, velocity, r omega) after the impulse."""
    centre, velocity, spin = lab
    normal_impulse = model.m * (1 + model.restitution) * jnp.maximum(-(velocity @ normal), 0.0)
    slip = slip_velocity(velocity, spin, normal)
    tangential = slip - (slip @ normal) * normal
    size = safe_sqrt(tangential @ tangential)
    needed = model.k * model.m * size / (1 + model.k)
    stick = jnp.asarray(True)
    if model.mu_static is not None and not force_stick:
        stick = needed <= model.mu_static * normal_impulse
    # Sticking: the impulse -k m v_t / (1 + k) stops the slip (and is finite at k = 0).
    share = tangential / (1 + model.k)
    stuck = (velocity - model.k * share, spin + jnp.cross(normal, share))
    k = jnp.where(model.k > 0, model.k, 1.0)
    friction = -kinetic(model) * normal_impulse * unit(tangential, jnp.zeros(3))
    sliding = (velocity + friction / model.m, spin - jnp.cross(normal, friction) / (k * model.m))
    velocity, spin = jax.tree.map(lambda a, b: jnp.where(stick, a, b), stuck, sliding)
    if model.rolling == "rubber":
        spin = jnp.where(stick, spin - (spin @ normal) * normal, spin)
    return centre, velocity + normal_impulse * normal / model.m, spin


def contact_forces(model, u: Array) -> tuple[Scalar, Array]:
    """(N, the tangential friction rolling needs) of a packed rolling state."""
    state = rolling_state(model, u)
    ball = model.rolling_ball
    return ball.normal_force(state), _rolling.friction_vector(ball, state)


def grips(model, normal_force: Scalar, friction: Array) -> Array:
    """Whether mu_s N holds the friction rolling needs (always under unbounded friction)."""
    if model.mu_static is None:
        return jnp.asarray(True)
    return safe_sqrt(friction @ friction) <= model.mu_static * normal_force


def enter_contact(model, lab: tuple, p: Array, lost: Scalar):
    """A touching ball put in contact: its centre on the offset surface, its normal velocity
    removed, a slip too small to slide (any slip under unbounded friction) stopped by a sticking
    impulse; then rolling if mu_s N holds, sliding if not, and flying (a graze) where N < 0.
    p is the contact point below the centre (`contact_geometry.gap`).

    **Returns:** (mode, packed state, slip direction); the energy the entry removes is not yet in
    the packed state's lost slot (the caller adds it)."""
    ball = model.rolling_ball
    centre, velocity, spin = lab
    normal = ball.normal(p)
    centre, velocity = ball.centre(p), velocity - (velocity @ normal) * normal
    slip = slip_velocity(velocity, spin, normal)
    small = safe_sqrt(slip @ slip) <= ENTRY_TOLERANCE * speed_scale(model, velocity, spin)
    if model.mu_static is None:
        small = jnp.asarray(True)
    touching = (centre, velocity, spin)
    stuck = impulse(model, touching, normal, force_stick=True)
    rolling = packed(ball, Mode.ROLLING, p, contact_rates(ball, p, stuck[1]), stuck, lost)
    normal_force, friction = contact_forces(model, rolling)
    stuck_mode = jnp.where(grips(model, normal_force, friction), Mode.ROLLING, Mode.SLIDING)
    stuck_mode = jnp.where(normal_force < 0, Mode.FLYING, stuck_mode)
    sliding = packed(ball, Mode.SLIDING, p, contact_rates(ball, p, velocity), touching, lost)
    direction = unit(slip, unit(-friction, jnp.zeros(3)))
    leaves = sliding_parts(model, sliding, direction)[0] < 0
    mode = jnp.where(small, stuck_mode, jnp.where(leaves, Mode.FLYING, Mode.SLIDING))
    chosen = jax.tree.map(lambda a, b: jnp.where(small, a, b), stuck, touching)
    qdot = jnp.where(small, rolling[1:4:2], sliding[1:4:2])
    anchor = jnp.where(small, unit(-friction, direction), direction)
    return mode, packed(ball, mode, p, qdot, chosen, lost), anchor


def transition(model, u: Array, mode, anchor: Array, which):
    """The state across the transition stop `which` (an index into `TRANSITIONS`) at u.

    **Returns:** (mode after, packed state after, its slip direction, the `ContactEvent` recorded
    or NO_EVENT: a slip that turned rather than stopped re-anchors with no event). The lost slot
    gains the mechanical energy the map removes."""
    ball = model.rolling_ball
    lab, lost = lab_of(ball, u, mode), u[LOST]
    centre, velocity, spin = lab
    q, qdot = u[0:4:2], u[1:4:2]
    nearest = gap(ball, centre)[1]
    normal = ball.normal(nearest)
    hit = impulse(model, lab, normal)
    rebounds = model.restitution * jnp.maximum(-(velocity @ normal), 0.0) > model.landing_speed
    slip = slip_velocity(velocity, spin, normal)
    turned = safe_sqrt(slip @ slip) > GRIP_RESIDUAL * speed_scale(model, velocity, spin)
    impact = which == IMPACT_STOP
    entry = enter_contact(model, jax.tree.map(lambda a, b: jnp.where(impact, a, b), hit, lab),
                          nearest, lost)  # fmt: skip
    # A rebound flies on from the offset surface (the event fires a hair inside it).
    rebound = packed(ball, Mode.FLYING, q, qdot, (ball.centre(nearest), *hit[1:]), lost)
    friction = contact_forces(model, u)[1]
    choices = [  # by stop: (mode, state, direction, event)
        (Mode.FLYING, packed(ball, Mode.FLYING, q, qdot, lab, lost), anchor, ContactEvent.LIFTOFF),
        (entry[0], entry[1], entry[2],
         jnp.where(entry[0] == Mode.ROLLING, ContactEvent.GRIP, NO_EVENT)),
        (entry[0], entry[1], entry[2], ContactEvent.IMPACT),
        (Mode.SLIDING, packed(ball, Mode.SLIDING, q, qdot, lab, lost), unit(-friction, anchor),
         ContactEvent.SLIP),
    ]  # fmt: skip
    choices[1] = _where(turned, (Mode.SLIDING, u, unit(slip, anchor), NO_EVENT), choices[1])
    choices[2] = _where(rebounds, (Mode.FLYING, rebound, anchor, ContactEvent.IMPACT), choices[2])
    after = choices[0]
    for index, choice in enumerate(choices[1:], start=1):
        after = _where(which == index, choice, after)
    mode_after, state, direction, event = after
    drop = energy(ball, lab) - energy(ball, lab_of(ball, state, mode_after))
    return mode_after, state.at[LOST].set(lost + drop), direction, event


def _where(flag, a: tuple, b: tuple) -> tuple:
    return tuple(jnp.where(flag, x, y) for x, y in zip(a, b, strict=True))


LIFTOFF_STOP, GRIP_STOP, IMPACT_STOP, SLIP_STOP = range(4)
"""The transition stops' order in a segment's stops (slip last, absent under unbounded
friction)."""


def forces_at(model, mode, u: Array, anchor: Array) -> tuple[Scalar, Scalar]:
    """(N, the tangential contact force's size) of a packed state in `mode`: the friction
    rolling needs, mu_k N sliding, (0, 0) in flight."""
    rolling_force, friction = contact_forces(model, u)
    sliding_force = sliding_parts(model, u, anchor)[0]
    normal = jnp.where(mode == Mode.ROLLING, rolling_force, sliding_force)
    needed = jnp.where(
        mode == Mode.ROLLING, safe_sqrt(friction @ friction), kinetic(model) * sliding_force
    )
    flying = mode == Mode.FLYING
    return jnp.where(flying, 0.0, normal), jnp.where(flying, 0.0, needed)


def transition_summaries(record: dict) -> dict[str, Scalar]:
    """From a solve's record: the number of impacts, and the time and centre (x, y) of the first
    lift-off and of the first landing after it (NaN where there is none)."""
    kinds, times, states = record["event_kind"], record["event_t"], record["event_state"]
    lifts = kinds == ContactEvent.LIFTOFF
    landings = (kinds == ContactEvent.IMPACT) & (jnp.cumsum(lifts) > 0)
    out = {"impacts": jnp.sum(kinds == ContactEvent.IMPACT)}
    for name, events in (("liftoff", lifts), ("landing", landings)):
        first, found = jnp.argmax(events), jnp.any(events)
        out[f"first_{name}_t"] = jnp.where(found, times[first], jnp.nan)
        out[f"first_{name}_x"] = jnp.where(found, states[first, 0], jnp.nan)
        out[f"first_{name}_y"] = jnp.where(found, states[first, 1], jnp.nan)
    return out

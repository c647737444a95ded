"""Where a ball is and how it moves, in each contact mode's own coordinates and in the lab frame.

Each mode of a `ContactBall` integrates its own coordinates, packed into one vector of
`SOLVER_DIM` numbers so that a batch of balls in different modes shares one solve
(docs/contact-modes.md):

- rolling: `RollingBall`'s state (x, xdot, y, ydot, spin) of the contact point (spin 0 for the
  rubber ball), so the contact and the no-slip constraint hold exactly;
- sliding: the contact point (x, xdot, y, ydot) and the spin vector r omega (3);
- flying: the centre (3), its velocity (3) and r omega (3).

The last slot is the energy lost so far. The spin is carried as r omega, a speed, as the
rolling models carry theirs. The lab state is (centre, velocity, r omega); `ContactBall` shows
omega itself.
"""

import jax
import jax.numpy as jnp

from .._core.checks import safe_sqrt
from .._core.modes import Mode
from .._core.types import Array, Float, Scalar

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz")
CONTACT_OBSERVABLES = {
    "x": ("m", "x of the ball's centre"),
    "y": ("m", "y of the ball's centre"),
    "z": ("m", "height of the ball's centre"),
    "vx": ("m/s", "x velocity of the centre"),
    "vy": ("m/s", "y velocity of the centre"),
    "vz": ("m/s", "z velocity of the centre"),
    "wx": ("rad/s", "x angular velocity"),
    "wy": ("rad/s", "y angular velocity"),
    "wz": ("rad/s", "z angular velocity"),
    "contact_x": ("m", "x of the contact point below the centre"),
    "contact_y": ("m", "y of the contact point below the centre"),
    "contact_z": ("m", "height of the contact point below the centre"),
    "gap": ("m", "height above the offset surface times n_z: the distance to first order"),
    "speed": ("m/s", "speed |v| of the centre"),
    "kinetic_energy": ("J", "kinetic energy m |v|^2 / 2 + k m r^2 |w|^2 / 2"),
    "potential_energy": ("J", "potential energy m g z of the centre"),
    "energy": ("J", "mechanical energy E = T + V"),
    "angular_momentum": ("kg m^2/s", "L_z = m (x v_y - y v_x) + k m r^2 w_z"),
    "normal_force": ("N", "normal force of the mode the state is in (0 in flight)"),
    "friction_force": ("N", "tangential contact force: what rolling needs, or mu_k N sliding"),
}
"""Every sampled quantity of a ContactBall's Trajectory: name -> (units, description); the
trajectory adds each sample's `mode` and the `energy_lost` so far."""

SOLVER_DIM = 10
"""The length of the vector every mode's coordinates are packed into."""
LOST = 9
"""The slot of the energy lost so far."""
NEWTON_ITERATIONS = 8
"""Newton steps for the contact point below the centre: from the point straight below, within
one radius of it, the convergence is quadratic while the radius is below the radius of
curvature (the ball fits), however high the centre is."""


def offset_point(ball, centre: Float[Array, "3"]) -> Array:
    """The contact point q = (x, y) whose offset point P(q) + r n(q) lies on the vertical
    through `centre`: Newton's method on c(q)_xy = centre_xy from q = centre_xy
    (docs/contact-modes.md). A centre on the offset surface touches the surface at q."""
    target = centre[:2]

    def step(_, q):
        horizontal, jacobian = jax.linearize(lambda p: ball.centre(p)[:2], q)
        matrix = jax.vmap(jacobian, out_axes=1)(jnp.eye(2))
        # Where the offset map folds (a radius that does not fit), a plain step stays finite.
        folds = jnp.linalg.det(matrix) <= 0
        return q - jnp.linalg.solve(jnp.where(folds, jnp.eye(2), matrix), horizontal - target)

    return jax.lax.fori_loop(0, NEWTON_ITERATIONS, step, target)


def contact_rates(ball, q: Array, velocity: Array) -> Array:
    """The contact point's rate qdot with J qdot the tangential part of `velocity`,
    J = dc/dq the centre's Jacobian (a least-squares solve of J^T J qdot = J^T v)."""
    jacobian = jax.jacfwd(ball.centre)(q)
    return jnp.linalg.solve(jacobian.T @ jacobian, jacobian.T @ velocity)


def gap(ball, centre: Array) -> tuple[Scalar, Array]:
    """(the gap, the contact point below the centre): the gap is the centre's height above the
    offset surface times n_z there, so it is 0 exactly where the ball touches, has the sign of
    the distance minus the radius everywhere, and equals it to first order near the surface."""
    q = offset_point(ball, centre)
    return (centre[2] - ball.centre(q)[2]) * ball.normal(q)[2], q


def rolling_lab(ball, u: Array) -> tuple[Array, Array, Array]:
    """(centre, velocity, r omega) of a rolling state: r omega = n x v + spin n."""
    q, qdot = u[0:4:2], u[1:4:2]
    centre, velocity = jax.jvp(ball.centre, (q,), (qdot,))
    normal = ball.normal(q)
    spin = u[4] if ball.rolling == "marble" else 0.0
    return centre, velocity, jnp.cross(normal, velocity) + spin * normal


def sliding_lab(ball, u: Array) -> tuple[Array, Array, Array]:
    """(centre, velocity, r omega) of a sliding state."""
    q, qdot = u[0:4:2], u[1:4:2]
    centre, velocity = jax.jvp(ball.centre, (q,), (qdot,))
    return centre, velocity, u[4:7]


def lab_of(ball, u: Array, mode) -> tuple[Array, Array, Array]:
    """(centre, velocity, r omega) of a packed state in `mode`."""
    rolling, sliding = rolling_lab(ball, u), sliding_lab(ball, u)
    flying = (u[0:3], u[3:6], u[6:9])
    return jax.tree.map(
        lambda a, b, c: jnp.where(mode == Mode.ROLLING, a, jnp.where(mode == Mode.SLIDING, b, c)),
        rolling, sliding, flying,
    )  # fmt: skip


def packed(ball, mode, q: Array, qdot: Array, lab: tuple, lost: Scalar) -> Array:
    """The packed state in `mode` of a ball with contact (q, qdot) and lab state
    (centre, velocity, r omega); q and qdot are unused in flight."""
    centre, velocity, spin = lab
    contact = jnp.stack([q[0], qdot[0], q[1], qdot[1]])
    normal_spin = spin @ ball.normal(q) if ball.rolling == "marble" else 0.0
    rolling = jnp.concatenate([contact, jnp.stack([normal_spin]), jnp.zeros(4)])
    sliding = jnp.concatenate([contact, spin, jnp.zeros(2)])
    flying = jnp.concatenate([centre, velocity, spin])
    body = jnp.where(
        mode == Mode.ROLLING, rolling, jnp.where(mode == Mode.SLIDING, sliding, flying)
    )
    return jnp.append(body, lost)


def slip_velocity(velocity: Array, spin: Array, normal: Array) -> Array:
    """The contact point's velocity v - r omega x n."""
    return velocity - jnp.cross(spin, normal)


def speed_scale(ball, velocity: Array, spin: Array) -> Scalar:
    """|v| + r |omega| + sqrt(g r): the speed against which small slips are judged."""
    return safe_sqrt(velocity @ velocity) + safe_sqrt(spin @ spin) + safe_sqrt(ball.g * ball.radius)


def length_and_speed(ball, lab: tuple) -> tuple[Scalar, Scalar]:
    """The scales of a lab state: L the centre's distance from the vertical axis (at least the
    radius), V the largest of the speeds and sqrt(g L)."""
    centre, velocity, spin = lab
    length = jnp.maximum(jnp.hypot(centre[0], centre[1]), ball.radius)
    return length, jnp.maximum(speed_scale(ball, velocity, spin), safe_sqrt(ball.g * length))


def unit(vector: Array, fallback: Array) -> Array:
    """vector / |vector|, or `fallback` where the vector is 0."""
    size = safe_sqrt(vector @ vector)
    return jnp.where(size > 0, vector / jnp.where(size > 0, size, 1.0), fallback)


def energy(ball, lab: tuple) -> Scalar:
    """m |v|^2 / 2 + k m |r omega|^2 / 2 + m g z of the centre."""
    centre, velocity, spin = lab
    kinetic = 0.5 * ball.m * (velocity @ velocity + ball.k * spin @ spin)
    return kinetic + ball.m * ball.g * centre[2]

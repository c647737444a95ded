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
    "contact_x": ("m", "x of the surface point nearest the centre"),
    "contact_y": ("m", "y of the surface point nearest the centre"),
    "contact_z": ("m", "height of the surface point nearest the centre"),
    "gap": ("m", "distance from the surface to the ball (0 in contact)"),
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
"""Newton steps for the surface point nearest the centre, from the point below it (or a
guess): quadratic convergence from within a small fraction of the radius of curvature."""


def nearest_point(surface, centre: Float[Array, "3"], guess: Float[Array, "2"]) -> Array:
    """The surface point (x, y) nearest to `centre`: Newton's method on |c - P(p)|^2 / 2 from
    `guess`, with P(p) = (p, f(p)) (docs/contact-modes.md)."""

    def step(_, p):
        gradient = surface.gradient(p[0], p[1])
        gap = centre[2] - surface.height(p[0], p[1])
        residual = (p - centre[:2]) - gap * gradient
        metric = jnp.eye(2) + jnp.outer(gradient, gradient)
        hessian = metric - gap * surface.hessian(p[0], p[1])
        # Far above a curved surface the distance may have no minimum near p: a step on the
        # metric alone keeps every value (and every derivative) finite there.
        minimum = (hessian[0, 0] > 0) & (jnp.linalg.det(hessian) > 0)
        return p - jnp.linalg.solve(jnp.where(minimum, hessian, metric), residual)

    return jax.lax.fori_loop(0, NEWTON_ITERATIONS, step, guess)


def contact_rates(ball, q: Array, velocity: Array) -> Array:
    """The contact point's rate qdot with J qdot the tangential part of `velocity`,
    J = dc/dq the centre's Jacobian (a least-squares solve of J^T J qdot = J^T v)."""
    jacobian = jax.jacfwd(ball.centre)(q)
    return jnp.linalg.solve(jacobian.T @ jacobian, jacobian.T @ velocity)


def gap(ball, centre: Array, guess: Array) -> tuple[Scalar, Array]:
    """(the centre's distance from the surface minus the radius, the nearest point)."""
    surface = ball.surface
    p = nearest_point(surface, centre, guess)
    offset = centre - jnp.stack([p[0], p[1], surface.height(p[0], p[1])])
    return offset @ ball.normal(p) - ball.radius, p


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

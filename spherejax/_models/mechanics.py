"""Euler–Lagrange accelerations from any Lagrangian L(q, qdot) and generalized force, by autodiff.

    d/dt (dL/dqdot) - dL/dq = Q          (eqs. 15 and 45 of the paper)

expands to  M(q, qdot) qddot = dL/dq + Q - (d^2 L / dqdot dq) qdot  with the mass matrix
M = d^2 L / dqdot^2. Trailing coordinates may be driven (a turning surface's angle): their rates
are given and their accelerations zero, so only the rows and columns of the free ones are solved.
The mixed term is one forward-mode product (a `jax.jvp` of the momentum
p = dL/dqdot along qdot), M is `jax.jacfwd` of p in qdot, and the small system is solved in closed
form for one or two degrees of freedom and by LU otherwise. This is a few percent faster than one
`jax.linearize` of p serving both, and about 2.7x faster than `jax.hessian` with an LU solve
(benchmarks/eom_overhead.py).
"""

from collections.abc import Callable

import jax
import jax.numpy as jnp

from .._core.types import Array, Float

Lagrangian = Callable[[Array, Array], Array]


def _solve_small(matrix: Float[Array, "d d"], rhs: Float[Array, " d"]) -> Float[Array, " d"]:
    """Solve a symmetric-positive system of dimension d; closed form for d <= 2."""
    d = rhs.shape[0]
    if d == 1:
        return rhs / matrix[0, 0]
    if d == 2:
        (m00, m01), (m10, m11) = matrix[0], matrix[1]
        det = m00 * m11 - m01 * m10
        return jnp.stack([m11 * rhs[0] - m01 * rhs[1], m00 * rhs[1] - m10 * rhs[0]]) / det
    return jnp.linalg.solve(matrix, rhs)


def euler_lagrange_accelerations(
    lagrangian: Lagrangian,
    q: Float[Array, " d"],
    qdot: Float[Array, " d"],
    force: Float[Array, " d"] | None = None,
    free: int | None = None,
) -> Float[Array, " f"]:
    """The accelerations qddot that the Euler–Lagrange equations with force Q give.

    **Arguments:**
    - `lagrangian`: L(q, qdot), a scalar function of two 1-D arrays.
    - `q`, `qdot`: generalized coordinates and velocities.
    - `force`: the generalized (non-conservative) force Q, or None for zero.
    - `free`: how many leading coordinates are free (all by default); the others are driven at
      the rates given in qdot, with zero acceleration.

    **Returns:** qddot of the free coordinates.
    """
    dl_dq = jax.grad(lagrangian, argnums=0)(q, qdot)
    momentum = jax.grad(lagrangian, argnums=1)
    _, mixed = jax.jvp(lambda coords: momentum(coords, qdot), (q,), (qdot,))
    mass = jax.jacfwd(momentum, argnums=1)(q, qdot)
    rhs = dl_dq - mixed if force is None else dl_dq - mixed + force
    free = q.shape[0] if free is None else free
    return _solve_small(mass[:free, :free], rhs[:free])

"""Dissipative forces on the rolling sphere: air drag as a power series in speed (eq. 44)."""

import abc

import equinox as eqx
import jax.numpy as jnp

from .._core.types import Array, ArrayLike, Float, Scalar


class AbstractDrag(eqx.Module):
    """A force opposing the velocity, F = -damping(|v|) v, entering as a generalized force."""

    @abc.abstractmethod
    def damping(self, speed: Scalar) -> Scalar:
        """|F| / |v| as a function of the speed |v| (finite at |v| = 0)."""


class PowerSeriesDrag(AbstractDrag):
    """Air drag |F| = sum_j c_j |v|**j, eq. (44); c_j has units kg m^(1-j) s^(j-2).

    The generalized force is Q_i = -sum_j c_j |v|**(j-1) d(|v|^2/2)/d(qdot_i), eq. (48).

    **Arguments:** `coeffs`, the sequence (c_1, c_2, ...), all finite and non-negative.
    """

    coeffs: Float[Array, " terms"]

    def __init__(self, coeffs: ArrayLike):
        coeffs = jnp.atleast_1d(jnp.asarray(coeffs, dtype=float))
        if coeffs.ndim != 1:
            raise ValueError(
                f"PowerSeriesDrag needs a 1-D sequence of coefficients (c1, c2, ...), got shape "
                f"{coeffs.shape}."
            )
        self.coeffs = coeffs

    def damping(self, speed: Scalar) -> Scalar:
        powers = jnp.arange(self.coeffs.shape[-1], dtype=self.coeffs.dtype)
        # speed**0 must be 1 at speed 0 (a linear drag term), and its gradient finite there.
        positive = speed > 0
        safe_speed = jnp.where(positive, speed, 1.0)
        terms = jnp.where(positive | (powers == 0), safe_speed**powers, 0.0)
        return jnp.sum(self.coeffs * terms)

"""The paper's special cases (Sections 2.2 and 4.2) and elliptic orbits (Section 3.1).

Values follow `docs/paper.md`, our reading of the paper's hard-to-read numbers:
- case 2 uses y0 = (0.5, 0.5, 0, 1); case 4 uses phidot0 = 0.5 (unreadable in print);
- case 5 keeps the printed values, although its energy is then positive (the sphere escapes);
- "1a" is case 1 with rhodot0 = 0 (the paper gives it with drag c1 = c2 = 0.01);
- elliptic orbits use k = 0 and the gravity-well surface a = -GM/g, n = -1, h = 0; orbit 3's
  garbled G is 6e-11, the value for which eq. (41) reproduces the printed phidot0 (6.674e-11
  does not: it gives a periapsis 14% short of l sqrt(GM/g)).
Each case's t1 is the longest duration that the paper's figures show for it.
"""

import math

import equinox as eqx
import jax.numpy as jnp

from .._core.types import Array, Float
from .._surfaces.profiles import PowerSurface
from .drag import PowerSeriesDrag
from .polar import RollingSphere


class Case(eqx.Module):
    """A preset: `model`, initial state `y0` (paper order), duration `t1`, and a `name`."""

    name: str = eqx.field(static=True)
    model: RollingSphere
    y0: Float[Array, "4"]
    t1: float = eqx.field(static=True)


# case: (surface (a, h, n), k, g, y0, t1 without drag)
_SPECIAL = {
    "1": ((1.0, 0.0, 1.0), 0.4, 1.0, (1.0, 1.0, 0.0, 3.0), 400.0),
    "1a": ((1.0, 0.0, 1.0), 0.4, 1.0, (1.0, 0.0, 0.0, 3.0), 250.0),
    "2": ((1.0, 0.0, 0.5), 0.6, 1.0, (0.5, 0.5, 0.0, 1.0), 500.0),
    "3": ((1.0, 2.0, 2.0), 0.01, 1.0, (1.3, 0.5, 0.1, 0.5), 500.0),
    "4": ((0.2, 1.8, 3.0), 0.1, 0.7, (0.6, 0.7, 1.0, 0.5), 700.0),
    "5": ((-1.0, 0.0, -1.0), 0.0, 1.0, (1.0, 0.5, 0.0, 3.0), 600.0),
    "6": ((-0.1, 0.08, -1 / 3), 0.5, 1.0, (0.5, 0.0, 1.0, 0.22600245), 800.0),
    "7": ((-0.1, 0.08, -1 / 3), 0.5, 1.0, (0.5, 0.0, 1.0, 0.22600244), 50.0),
}

# case: (drag coefficients c1, c2, ..., t1 with drag), "Friction Parameters" of Section 4.2
_DRAG = {
    "1": ((0.01,), 250.0),
    "1a": ((0.01, 0.01), 250.0),
    "2": ((0.01, 0.02), 170.0),
    "3": ((0.08,), 700.0),
    "4": ((0.040, 0.030, 0.020, 0.010), 90.0),
    "5": ((0.001, 0.001, 0.002, 0.002, 0.003, 0.003), 60.0),
}

# orbit: (G, M, g, l, rho0, phi0, rhodot0, phidot0, duration), Figs. 18-19
_ELLIPTIC = {
    1: (1.0, 1.0, 1.0, 70.0, 70.0, 0.0, 0.0, 0.00231473, 190_000.0),
    2: (1.0, 1.0, 1.0, 90.0, 100.0, 0.0, 0.0372136, -0.00124006, 30_000.0),
    3: (6e-11, 2e30, 10.0, 60.0, 1e12, -math.pi / 4, 10788.3, 6.82306e-9, 1.06e9),
    4: (1.0, 1.0, 1.0, 70.0, 70.0, 0.0, 0.0, 0.00171473, 52_000.0),
    5: (4.0, 3.0, 10.0, 50.0, 100.0, math.pi / 3, 0.229464, 0.00327871, 8_000.0),
    6: (2.0, 1.0, 1.0, 70.0, 400.0, 0.0, 0.0, 0.000111352, 3_000_000.0),
}

SPECIAL_CASES = tuple(_SPECIAL)
DRAG_CASES = tuple(_DRAG)
ELLIPTIC_ORBITS = tuple(_ELLIPTIC)


def special_case(case: int | str, friction: bool = False) -> Case:
    """The paper's special case 1-7 (or "1a"), without or with air drag.

    **Arguments:** `case`, 1-7 or "1a"; `friction`, use the paper's drag coefficients (given for
    cases 1, 1a, 2, 3, 4, 5 only).

    **Returns:** a `Case` with the model, y0, t1 and name.
    """
    key = str(case)
    if key not in _SPECIAL:
        raise ValueError(f"special case must be one of {', '.join(SPECIAL_CASES)}; got {case!r}.")
    (a, h, n), k, g, y0, t1 = _SPECIAL[key]
    drag, name = None, f"special case {key}"
    if friction:
        if key not in _DRAG:
            raise ValueError(
                f"the paper gives drag coefficients for cases {', '.join(DRAG_CASES)} only, not "
                f"for case {key}; build a RollingSphere with your own PowerSeriesDrag."
            )
        coeffs, t1 = _DRAG[key]
        drag, name = PowerSeriesDrag(coeffs), f"special case {key} with drag"
    model = RollingSphere(PowerSurface(a, h, n), k=k, g=g, m=1.0, drag=drag)
    return Case(name, model, jnp.asarray(y0, dtype=float), t1)


def elliptic_orbit(orbit: int) -> Case:
    """The paper's elliptic orbit 1-6 on the gravity well a = -GM/g, n = -1, h = 0 with k = 0.

    **Returns:** a `Case`; y0 is in our order (rho, rhodot, phi, phidot), whereas the paper prints
    (rho0, phi0, rhodot0, phidot0).
    """
    if orbit not in _ELLIPTIC:
        raise ValueError(f"elliptic orbit must be one of 1-6; got {orbit!r}.")
    big_g, mass, g, _, rho0, phi0, rhodot0, phidot0, t1 = _ELLIPTIC[orbit]
    surface = PowerSurface(a=-big_g * mass / g, h=0.0, n=-1.0)
    model = RollingSphere(surface, k=0.0, g=g, m=1.0)
    y0 = jnp.asarray((rho0, rhodot0, phi0, phidot0), dtype=float)
    return Case(f"elliptic orbit {orbit}", model, y0, t1)


def elliptic_orbit_constants(orbit: int) -> dict[str, float]:
    """The constants (G, M, g, l) of elliptic orbit 1-6; periapsis = l sqrt(GM/g), eq. (40)."""
    if orbit not in _ELLIPTIC:
        raise ValueError(f"elliptic orbit must be one of 1-6; got {orbit!r}.")
    big_g, mass, g, ell = _ELLIPTIC[orbit][:4]
    return {"G": big_g, "M": mass, "g": g, "l": ell}

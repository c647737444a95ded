"""The gravity well (Section 3.1): Kepler surfaces, orbital elements, and how Keplerian it is.

Where the slope is small (f'^2 << 1, eq. 28) a sphere on z = a / rho feels g |a| / (1 + k) as its
Newtonian GM, so the Kepler surface for a given GM is a = -(1 + k) GM / g, n = -1, h = 0 (the
paper's eq. (33) is the case k = 0), and criterion (34) reads rho >> sqrt((1 + k) GM / g). The
radial kinetic term keeps its factor (1 + f'^2): that, and nothing else, makes the orbits precess
and their periods differ from Kepler's third law.
"""

from typing import NamedTuple

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._core.checks import concrete_values
from .._core.types import Array, ArrayLike
from .._models.polar import RollingSphere
from .._surfaces.profiles import PowerSurface
from . import orbits as analysis


def kepler_surface(GM: ArrayLike, g: ArrayLike, k: ArrayLike = 0.0) -> PowerSurface:
    """The surface whose orbits are nearly Kepler ellipses about GM: a = -(1 + k) GM / g, n = -1."""
    return PowerSurface(a=-(1 + jnp.asarray(k)) * jnp.asarray(GM) / g, h=0.0, n=-1.0)


def kepler_criterion(GM: ArrayLike, g: ArrayLike, rho: ArrayLike, k: ArrayLike = 0.0) -> Array:
    """sqrt((1 + k) GM / g) / rho, which criterion (34) needs to be << 1 (f' is its square)."""
    return jnp.sqrt((1 + jnp.asarray(k)) * jnp.asarray(GM) / g) / jnp.asarray(rho)


class OrbitalElements(NamedTuple):
    """Newtonian elements of the orbit through a state, per unit mass (eqs. 35-39)."""

    semi_major_axis: Array
    eccentricity: Array
    periapsis: Array
    apoapsis: Array  # inf for unbound orbits
    period: Array  # nan for unbound orbits
    energy: Array  # per unit mass
    angular_momentum: Array  # per unit mass


def orbital_elements(GM: ArrayLike, y0: ArrayLike) -> OrbitalElements:
    """The Kepler elements of the orbit through y0 = (rho, rhodot, phi, phidot) about GM."""
    rho, rhodot, _, phidot = jnp.asarray(y0, dtype=float)
    energy = 0.5 * (rhodot**2 + rho**2 * phidot**2) - GM / rho
    h = rho**2 * phidot
    eccentricity = jnp.sqrt(jnp.maximum(1 + 2 * energy * h**2 / GM**2, 0.0))
    semi_major = -GM / (2 * energy)
    periapsis = h**2 / (GM * (1 + eccentricity))
    bound = energy < 0
    apoapsis = jnp.where(bound, semi_major * (1 + eccentricity), jnp.inf)
    period = jnp.where(bound, 2 * jnp.pi * jnp.sqrt(jnp.abs(semi_major) ** 3 / GM), jnp.nan)
    return OrbitalElements(semi_major, eccentricity, periapsis, apoapsis, period, energy, h)


def phidot_for_periapsis(
    GM: ArrayLike, rho0: ArrayLike, rhodot0: ArrayLike, periapsis: ArrayLike
) -> Array:
    """|phidot0| that puts the periapsis at `periapsis`, eq. (41), in closed form.

    Energy and angular momentum at rho0 and at the periapsis r_p give
    h^2 = (rhodot0^2 - 2 GM / rho0 + 2 GM / r_p) / (1 / r_p^2 - 1 / rho0^2), |phidot0| = h / rho0^2.
    Starting at the periapsis itself (rho0 = r_p, rhodot0 = 0) the equation is 0/0: any phidot0
    between the circular and the escape value fits, and the result is nan. The caller picks the
    sign.
    """
    rho0, rhodot0, r_p = (jnp.asarray(v, dtype=float) for v in (rho0, rhodot0, periapsis))
    h2 = (rhodot0**2 - 2 * GM / rho0 + 2 * GM / r_p) / (1 / r_p**2 - 1 / rho0**2)
    return jnp.where((h2 >= 0) & (r_p < rho0), jnp.sqrt(jnp.maximum(h2, 0.0)) / rho0**2, jnp.nan)


def rhodot_bound_limit(GM: ArrayLike, rho0: ArrayLike, periapsis: ArrayLike) -> Array:
    """|rhodot0| below which the orbit with periapsis r_p through rho0 is bound, eqs. (41) + (43).

    E < 0 with h from eq. (41) reduces to rhodot0^2 < 2 GM (rho0 - r_p) / rho0^2.
    """
    rho0, r_p = jnp.asarray(rho0, dtype=float), jnp.asarray(periapsis, dtype=float)
    return jnp.sqrt(2 * GM * (rho0 - r_p)) / rho0


class KeplerOrbit(eqx.Module):
    """A target Kepler ellipse for inverse design.

    **Arguments:** `semi_major_axis`, `eccentricity` (in [0, 1)), `GM`, and `periapsis_angle`
    (the direction of the periapsis, or None to leave the orientation free).
    """

    semi_major_axis: Array
    eccentricity: Array
    GM: Array
    periapsis_angle: Array | None

    def __init__(self, semi_major_axis, eccentricity, GM, periapsis_angle=None):
        self.semi_major_axis = jnp.asarray(semi_major_axis, dtype=float)
        self.eccentricity = jnp.asarray(eccentricity, dtype=float)
        self.GM = jnp.asarray(GM, dtype=float)
        self.periapsis_angle = (
            None if periapsis_angle is None else jnp.asarray(periapsis_angle, dtype=float)
        )

    def __check_init__(self):
        a, e, gm = (concrete_values(v) for v in (self.semi_major_axis, self.eccentricity, self.GM))
        if a is not None and gm is not None and not (np.all(a > 0) and np.all(gm > 0)):
            raise ValueError(f"KeplerOrbit needs semi_major_axis > 0 and GM > 0; got {a}, {gm}.")
        if e is not None and not np.all((e >= 0) & (e < 1)):
            raise ValueError(f"KeplerOrbit needs 0 <= eccentricity < 1 (an ellipse); got {e}.")

    @property
    def periapsis(self) -> Array:
        return self.semi_major_axis * (1 - self.eccentricity)

    @property
    def apoapsis(self) -> Array:
        return self.semi_major_axis * (1 + self.eccentricity)

    @property
    def period(self) -> Array:
        """Kepler's third law, 2 pi sqrt(a^3 / GM)."""
        return 2 * jnp.pi * jnp.sqrt(self.semi_major_axis**3 / self.GM)

    def radius(self, phi: ArrayLike) -> Array:
        """The ellipse r(phi) = a (1 - e^2) / (1 + e cos(phi - periapsis_angle))."""
        angle = jnp.asarray(phi) - (0.0 if self.periapsis_angle is None else self.periapsis_angle)
        e = self.eccentricity
        return self.semi_major_axis * (1 - e**2) / (1 + e * jnp.cos(angle))

    def periapsis_state(self) -> Array:
        """y0 = (r_p, 0, periapsis angle, v_p / r_p), the state at the periapsis."""
        r_p = self.periapsis
        speed = jnp.sqrt(self.GM * (1 + self.eccentricity) / r_p)
        angle = 0.0 if self.periapsis_angle is None else self.periapsis_angle
        return jnp.stack([r_p, jnp.zeros_like(r_p), jnp.asarray(angle, dtype=float), speed / r_p])


def _precession(apsidal_angle: Array) -> Array:
    """|apsidal angle| - 2 pi: positive where the apsides advance in the sense of motion."""
    return jnp.abs(apsidal_angle) - 2 * jnp.pi


def keplerian_deviation(model: RollingSphere, y0: ArrayLike, GM: ArrayLike) -> tuple[Array, Array]:
    """(precession per radial period, period / Kepler period - 1) of the orbit through y0.

    Both come from the quadratures of `spherejax.analysis`; the precession is |apsidal angle| - 2 pi
    (positive: the apsides advance in the sense of motion), and Kepler's period uses the Newtonian
    semi-major axis of the state about GM.
    """
    precession = _precession(analysis.apsidal_angle(model, y0))
    kepler_period = orbital_elements(GM, y0).period
    return precession, analysis.radial_period(model, y0) / kepler_period - 1


def well_deviation(
    ls: ArrayLike,
    eccentricity: float = 0.3,
    *,
    GM: float = 1.0,
    g: float = 1.0,
    k: float = 0.0,
    measure: bool = False,
) -> dict[str, Array]:
    """How Keplerian the well is: precession and period error against l (eq. 40).

    For each l, the orbit of the given eccentricity with periapsis l sqrt((1 + k) GM / g) on
    `kepler_surface(GM, g, k)`, started at its periapsis. With `measure=True` the same two
    quantities are also measured by integration (`analysis.measure_orbit`).

    **Returns:** a dict of arrays: l, precession, period_error (quadrature) and, when measured,
    measured_precession, measured_period_error.
    """
    model = RollingSphere(kepler_surface(GM, g, k), k=k, g=g)
    scale = np.sqrt((1 + k) * GM / g)
    rows = []
    for ell in np.atleast_1d(np.asarray(ls, dtype=float)):
        target = KeplerOrbit(ell * scale / (1 - eccentricity), eccentricity, GM)
        y0 = target.periapsis_state()
        row = [ell, *keplerian_deviation(model, y0, GM)]
        if measure:
            measured = analysis.measure_orbit(model, y0)
            row += [
                _precession(measured["apsidal_angle"]),
                measured["radial_period"] / target.period - 1,
            ]
        rows.append(jnp.stack([jnp.asarray(v, dtype=float) for v in row]))
    names = ["l", "precession", "period_error"]
    names += ["measured_precession", "measured_period_error"] if measure else []
    return dict(zip(names, jnp.stack(rows).T, strict=True))

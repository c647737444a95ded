"""The gallery (docs/gallery.md): every figure kind for every model kind, drawn from one short
solve a model, checked readable (tests/figure_checks.py) and written to docs/gallery/, so that a
broken figure fails here and shows as a missing picture on the page."""

import pathlib
import re
import warnings

import jax.numpy as jnp
import numpy as np
import pytest
from figure_checks import assert_readable

import spherejax as sj
from spherejax import plot

pytestmark = pytest.mark.xdist_group("gallery")  # one worker draws them all, then checks the page
GALLERY = pathlib.Path(__file__).parents[1] / "docs" / "gallery"
PAGE = GALLERY.parent / "gallery.md"
BOWL = sj.HeightField(lambda x, y, p: 0.3 * x**2 + 0.15 * y**2 + 0.05 * x * y)
CONTACT_LAWS = dict(k=0.4, mu_static=0.3, mu_kinetic=0.2, restitution=0.6, landing_speed=0.05)
THROWN = [1.0, 0.0, 0.8, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0]  # 0.4 m above the bowl at x = 1, sideways
OMEGA = 1.04  # inside the rotating saddle's trap window 1 < omega < 1.083 rad/s (k = 0.4, g = 1)


def _models():
    """name -> (model, y0, t1): the paper's polar model, a ball on a height field, a marble on
    it, a ball trapped on a rotating saddle, and a ball thrown onto the bowl that bounces and
    then rolls."""
    case = sj.cases.special_case(1)
    saddle = sj.RollingBall(sj.Rotating(sj.Paraboloid(1.0, -2.0), OMEGA), k=0.4)
    start = 2e-3  # at rest in the lab, near the centre (tests/test_rotating.py: trapped)
    return {
        "polar": (case.model, case.y0, 10.0),
        "height_field": (sj.RollingBall(BOWL, k=0.4), [1.0, 0.0, 0.0, 0.5], 10.0),
        "marble": (
            sj.RollingBall(BOWL, k=0.4, radius=0.1, rolling="marble"),
            [1.0, 0.0, 0.0, 0.5, 0.0],
            10.0,
        ),
        "rotating_saddle": (
            saddle,
            [start, 0.0, start, 0.0, 0.0],
            30.0,
        ),
        "contact": (sj.ContactBall(BOWL, radius=0.1, **CONTACT_LAWS), THROWN, 10.0),
    }


TRAJECTORY_FIGURES = {
    "orbit_xy": plot.orbit_xy,
    "trajectory_3d": lambda traj: plot.trajectory_3d(traj, resolution=30),
    "coordinates": plot.coordinates,
    "energies": plot.energies,
    "normal_force": plot.normal_force,
}
"""The figures of one trajectory, drawn for every model kind."""


def _save(fig, name: str) -> pathlib.Path:
    assert_readable(fig)
    path = GALLERY / f"{name}.png"
    fig.savefig(path, dpi=80)
    return path


@pytest.fixture(scope="module")
def written():
    GALLERY.mkdir(exist_ok=True)
    return set()


@pytest.mark.parametrize("kind", list(_models()))
def test_every_figure_of_every_model_kind(kind, written):
    model, y0, t1 = _models()[kind]
    traj = sj.simulate(model, jnp.asarray(y0), t1, num_points=401)
    assert int(traj.status) == sj.Status.SUCCESS, traj.message
    for figure, draw in TRAJECTORY_FIGURES.items():
        written.add(_save(draw(traj), f"{kind}_{figure}").name)
    if model.polar and not model.has_spin:  # the effective potential needs a conserved L_z
        written.add(_save(plot.effective_potential(model, y0), f"{kind}_effective_potential").name)
    if kind == "contact":  # the path by mode, with its transitions and energy balance
        assert np.sum(np.asarray(traj.contact_events.kind) >= 0) >= 3
        written.add(_save(plot.contact_modes(traj), f"{kind}_contact_modes").name)
    if kind == "rotating_saddle":  # the moving surface, animated over its whole run
        path = GALLERY / f"{kind}_animation.gif"
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the whole run: no warning of a shorter span
            last = plot.animate(traj, path, frames=40, fps=10, whole_run=True)
        assert last.axes[0].get_title() == f"t = {t1:.2f} s of {t1:.4g} s"
        assert path.stat().st_size < 5_000_000
        written.add(path.name)


def test_sweep_maps(written):
    case = sj.cases.special_case(6)
    axes = {"rho": np.linspace(0.3, 0.9, 8), "phidot": np.linspace(0.05, 1.2, 10)}
    y0s, _ = sj.sweep_grid(case.y0, axes)
    result = sj.sweep(case.model, y0s, 5.0, progress=False)
    written.add(_save(plot.sweep_map(result, model=case.model), "polar_sweep_outcomes").name)
    written.add(_save(plot.sweep_map(result, "rho_max"), "polar_sweep_rho_max").name)


def test_the_page_shows_every_picture_written(written):
    if len(written) < 4 * len(TRAJECTORY_FIGURES):
        pytest.skip("runs after the gallery's figures (the whole module)")
    shown = set(re.findall(r"\(gallery/([^)]+)\)", PAGE.read_text()))
    assert shown == written
    assert all(np.asarray((GALLERY / name).stat().st_size) > 0 for name in shown)

"""Figures render to an Agg canvas with the expected artists."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

import spherejax as sj
from spherejax import plot


@pytest.fixture(scope="module")
def traj():
    case = sj.cases.special_case(1)
    return sj.simulate(case.model, case.y0, 10.0, num_points=201)


def test_orbit_xy(traj):
    fig = plot.orbit_xy(traj)
    FigureCanvasAgg(fig).draw()
    line = fig.axes[0].lines[0]
    np.testing.assert_allclose(line.get_xdata(), traj.x)
    assert "x(t)" in fig.axes[0].get_xlabel()


def test_trajectory_3d(traj):
    fig = plot.trajectory_3d(traj, resolution=20)
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    assert len(ax.collections) == 1 and len(ax.lines) == 1
    assert ax.get_zlabel() == "z [m]"


def test_batches_are_refused(traj):
    case = sj.cases.special_case(1)
    batch = sj.simulate(case.model, np.stack([case.y0, case.y0]), 1.0, num_points=5)
    with pytest.raises(ValueError, match="one trajectory"):
        plot.orbit_xy(batch)


def test_keplerian_deviation():
    ls = np.array([3.0, 10.0, 30.0])
    fig = plot.keplerian_deviation(ls, 1 / ls**4, 2 / ls**4, 1.01 / ls**4, 2.02 / ls**4)
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    assert len(ax.lines) == 4 and ax.get_xscale() == "log"
    np.testing.assert_allclose(ax.lines[0].get_ydata(), 1 / ls**4)


def _drawn(fig):
    FigureCanvasAgg(fig).draw()
    return fig


def test_coordinates_energies_and_normal_force():
    case = sj.cases.special_case(3, friction=True)
    traj = sj.simulate(case.model, case.y0, 20.0, num_points=201)
    axes = _drawn(plot.coordinates(traj)).axes
    assert len(axes) == 4 and axes[2].get_xlabel() == "t [s]"
    np.testing.assert_allclose(axes[1].lines[0].get_ydata(), traj.rhodot)
    energy_axes = _drawn(plot.energies(traj)).axes[0]
    np.testing.assert_allclose(energy_axes.lines[2].get_ydata(), traj.energy)
    assert energy_axes.get_ylabel() == "energy [J]"
    force_axes = _drawn(plot.normal_force(traj)).axes[0]
    np.testing.assert_allclose(force_axes.lines[0].get_ydata(), traj.normal_force)
    np.testing.assert_allclose(force_axes.lines[1].get_ydata(), traj.normal_force_paper)


def test_effective_potential_marks_the_turning_points():
    case = sj.cases.special_case(1)
    ax = _drawn(plot.effective_potential(case.model, case.y0)).axes[0]
    rho_min, rho_max = sj.analysis.turning_points(case.model, case.y0)
    np.testing.assert_allclose(ax.lines[2].get_xdata(), [rho_min, rho_max])
    np.testing.assert_allclose(ax.lines[1].get_ydata()[0], case.model.energy(case.y0))


def test_sweep_map_and_fit_diagnostics():
    case = sj.cases.special_case(6)
    x, y = np.array([0.4, 0.6]), np.array([0.1, 0.5, 1.0])
    y0s, _ = sj.sweep_grid(case.y0, {"rho": x, "phidot": y})
    result = sj.sweep(case.model, y0s, 5.0, progress=False)
    fig = _drawn(plot.sweep_map(x, y, result, curves=[(x, [0.3, 0.2], "separatrix")]))
    ax = fig.axes[0]
    assert ax.get_legend() is not None and len(ax.lines) == 1 and len(ax.collections) == 1
    fake = sj.fit.FitResult(
        model=case.model, y0=np.asarray(case.y0), values={"surface.a": np.asarray(-0.1)},
        loss=1e-9, history=[1.0, 1e-3, 1e-9], steps=3, converged=True, message="converged",
    )  # fmt: skip
    left = _drawn(plot.fit_diagnostics(fake)).axes[0]
    assert left.get_yscale() == "log" and len(left.lines[0].get_ydata()) == 3


def test_animation_writes_a_gif(tmp_path, traj):
    path = tmp_path / "rolling.gif"
    plot.animate(traj, path, frames=5)
    assert path.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    with pytest.raises(ValueError, match=".gif or .mp4"):
        plot.animate(traj, tmp_path / "rolling.avi", frames=2)

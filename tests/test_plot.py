"""Figures render to an Agg canvas with the expected artists."""

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg

import spherejax as sj
from spherejax import plot
from spherejax._plot import animation, figures


@pytest.fixture(scope="module")
def traj():
    case = sj.cases.special_case(1)
    return sj.simulate(case.model, case.y0, 10.0, num_points=201)


def test_orbit_xy(traj):
    fig = plot.orbit_xy(traj)
    FigureCanvasAgg(fig).draw()
    path, start, end = fig.axes[0].lines
    np.testing.assert_allclose(path.get_xdata(), traj.x)
    np.testing.assert_allclose(start.get_xdata(), traj.x[:1])
    np.testing.assert_allclose(end.get_ydata(), traj.y[-1:])
    assert "x = " in fig.axes[0].get_xlabel() and "[m]" in fig.axes[0].get_xlabel()
    # The legend is the figure's, below the axes, so it never covers the path or its markers.
    assert fig.axes[0].get_legend() is None and len(fig.legends) == 1
    assert fig.axes[0].get_title().endswith("t = 0 to 10 s")


def test_a_stopped_solve_is_drawn_up_to_its_stop_with_the_reason():
    case = sj.cases.special_case(6)
    traj = sj.simulate_to_end(case.model, case.y0, case.t1, num_points=801)
    assert np.all(np.isfinite(traj.ys)) and float(traj.t[-1]) == float(traj.t_end)
    assert int(traj.status) == sj.Status.SINGULAR and abs(float(traj.t_end) - 13.4998) < 1e-4
    fig = _drawn(plot.orbit_xy(traj, "special case 6"))
    assert fig.axes[0].get_title() == "special case 6\nfalls in at t = 13.5 s"
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["start", "falls in"]
    # Every sample lies on the way in: 801 of them, where simulate gives 14 before 13.5 s.
    assert len(fig.axes[0].lines[0].get_xdata()) == 801


def test_trajectory_3d(traj):
    fig = plot.trajectory_3d(traj, resolution=20)
    FigureCanvasAgg(fig).draw()
    ax = fig.axes[0]
    assert len(ax.collections) == 1 and len(ax.lines) == 3  # path, start, end
    assert ax.get_zlabel() == "z [m]"
    assert fig.axes[1].get_ylabel() == "height z [m]"  # the colour bar


def test_a_short_path_is_drawn_on_a_surface_wide_enough_to_see():
    case = sj.cases.special_case(5)  # lifts off at 0.35 s, from rho = 1 to 1.44
    traj = sj.simulate_to_end(case.model, case.y0, 1.0, num_points=101)
    _drawn(plot.trajectory_3d(traj, resolution=20))
    x, y, _ = figures._surface_ring(traj, np.asarray(traj.rho), 20)
    assert np.ptp(np.hypot(x, y)) > 2 * np.ptp(np.asarray(traj.rho))


def test_samples_resolve_the_periapsis_of_case_1():
    # reproduce draws case 1 from 20001 samples over 400 s: phidot's sampled peaks are its
    # true maximum L / rho_min^2 (turning points by root finding) to 1e-3.
    case = sj.cases.special_case(1)
    traj = sj.simulate(case.model, case.y0, case.t1, num_points=20001)
    rho_min, _ = sj.analysis.turning_points(case.model, case.y0)
    peak = float(case.y0[0] ** 2 * case.y0[3] / rho_min**2)
    assert abs(np.max(np.asarray(traj.phidot)) / peak - 1) < 1e-3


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
    assert len(fig.legends) == 1 and len(ax.lines) == 1 and len(ax.collections) == 1
    fig = _drawn(plot.sweep_map(x, y, result, model=case.model))
    labels = {t.get_text() for t in fig.legends[0].get_texts()}
    assert labels == set(result.outcomes(case.model))
    assert {"bound", "falls in"} <= labels <= {"bound", "escapes", "falls in", "lifts off"}
    target = sj.kepler.KeplerOrbit(10.0, 0.3, 1.0)
    well = sj.RollingSphere(sj.kepler.kepler_surface(1.0, 1.0), k=0.0)
    fake = sj.fit.FitResult(
        model=well, y0=np.asarray(target.periapsis_state()), values={"surface.a": np.asarray(-1.0)},
        loss=1e-9, history=[1.0, 1e-3, 1e-9], steps=3, converged=True, message="converged",
    )  # fmt: skip
    left, right = _drawn(plot.fit_diagnostics(fake, target=target)).axes
    assert left.get_yscale() == "log" and len(left.lines[0].get_ydata()) == 3
    assert "surface.a = -1" in left.texts[0].get_text()
    fitted, ellipse = right.lines  # the exact well's orbit lies on the target ellipse
    radius = np.hypot(fitted.get_xdata(), fitted.get_ydata())
    assert abs(radius.min() / 7.0 - 1) < 1e-3 and abs(radius.max() / 13.0 - 1) < 1e-3
    assert np.ptp(np.hypot(ellipse.get_xdata(), ellipse.get_ydata())) == pytest.approx(6.0)


def test_animation_writes_a_gif(tmp_path, traj):
    path = tmp_path / "rolling.gif"
    fig = plot.animate(traj, path, frames=5)
    assert path.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert fig.axes[0].get_title() != "t = 0.00 s"  # each frame has its own time


def test_animation_frames_follow_the_motion(tmp_path):
    # Case 1 over 400 s, 28 radial periods: frames spread over all of it would jump 2.7 s each.
    case = sj.cases.special_case(1)
    traj = sj.simulate(case.model, case.y0, case.t1, num_points=20001)
    times = animation._frame_times(traj, 150)
    x, y = (np.interp(times, np.asarray(traj.t), np.asarray(c)) for c in (traj.x, traj.y))
    extent = max(np.ptp(np.asarray(traj.x)), np.ptp(np.asarray(traj.y)))
    assert np.max(np.hypot(np.diff(x), np.diff(y))) < extent / 40
    path = tmp_path / "case1.gif"
    plot.animate(traj, path)
    assert path.stat().st_size < 2_000_000
    with pytest.raises(ValueError, match=".gif or .mp4"):
        plot.animate(traj, tmp_path / "rolling.avi", frames=2)

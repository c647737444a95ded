"""Figures render to an Agg canvas with the expected artists, readable (tests/figure_checks.py)."""

import dataclasses
import pathlib

import numpy as np
import pytest
from figure_checks import assert_readable, legends_over_data, overlapping_tick_labels
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import LogNorm
from PIL import Image

import spherejax as sj
from spherejax import cli, plot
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


GRID_X, GRID_Y = np.array([0.4, 0.6]), np.array([0.1, 0.5, 1.0])


@pytest.fixture(scope="module")
def case6_sweep():
    case = sj.cases.special_case(6)
    y0s, _ = sj.sweep_grid(case.y0, {"rho": GRID_X, "phidot": GRID_Y})
    return case.model, sj.sweep(case.model, y0s, 5.0, progress=False)


def test_sweep_map_and_fit_diagnostics(case6_sweep):
    case = sj.cases.special_case(6)
    x, y = GRID_X, GRID_Y
    result = case6_sweep[1]
    with pytest.warns(DeprecationWarning, match="sweep_map\\(result, field=None"):
        fig = _drawn(plot.sweep_map(x, y, result, curves=[(x, [0.3, 0.2], "separatrix")]))
    ax = fig.axes[0]
    assert len(fig.legends) == 1 and len(ax.lines) == 1 and len(ax.collections) == 1
    with pytest.warns(DeprecationWarning):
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
    diagnostics = _drawn(plot.fit_diagnostics(fake, target=target))
    assert not legends_over_data(diagnostics) and not overlapping_tick_labels(diagnostics)
    left, right = diagnostics.axes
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


def test_sweep_map_knows_its_axes_units_and_outcome_words(case6_sweep, tmp_path):
    model, result = case6_sweep
    assert list(result.axes) == ["rho0", "phidot0"]
    np.testing.assert_array_equal(result.axes["phidot0"], np.tile(GRID_Y, 2))
    assert result.units["rho0"] == "m" and result.units["phidot0"] == "rad/s"
    fig = plot.sweep_map(result, model=model)
    assert_readable(fig)
    ax = fig.axes[0]
    assert ax.get_xlabel() == r"$\rho_0$ [m]" and ax.get_ylabel() == r"$\dot\varphi_0$ [rad/s]"
    # The words are those of outcome_counts (and so of the command's JSON), not status names.
    words = {t.get_text() for t in fig.legends[0].get_texts()}
    assert words == set(result.outcome_counts(model))
    plain = {t.get_text() for t in plot.sweep_map(result).legends[0].get_texts()}
    assert "reaches t1" in plain and not any(w.isupper() for w in plain)
    image = ax.collections[0].get_array().reshape(len(GRID_Y), len(GRID_X))
    names = sorted(words)
    outcomes = np.asarray(result.outcomes(model)).reshape(len(GRID_X), len(GRID_Y)).T
    np.testing.assert_array_equal(image, np.searchsorted(names, outcomes))
    # Transposed axes, by name with or without the 0.
    assert plot.sweep_map(result, x="phidot", y="rho0").axes[0].get_xlabel().endswith("[rad/s]")
    with pytest.raises(ValueError, match="'surface.a' is not a swept axis"):
        plot.sweep_map(result, x="surface.a")
    with pytest.raises(ValueError, match="no field 'rho_maximum'.*rho_max"):
        plot.sweep_map(result, "rho_maximum")
    # A store keeps the axes and units: the loaded result draws the same map.
    store = tmp_path / "six.zarr"
    stored = sj.sweep(model, result.y0, 5.0, store=str(store), progress=False)
    loaded = sj.SweepResult.load(store)
    for name in result.axes:
        np.testing.assert_array_equal(loaded.axes[name], result.axes[name])
    assert loaded.units == result.units == stored.units


def test_sweep_map_of_a_summary_has_a_colour_bar_in_its_unit_and_marks_early_stops(case6_sweep):
    _, result = case6_sweep
    fig = plot.sweep_map(result, "rho_max")
    assert_readable(fig)
    ax, bar = fig.axes
    assert bar.get_ylabel() == r"$\rho_{max}$ [m]"
    cells = ax.collections[0].get_array().reshape(len(GRID_Y), len(GRID_X))
    np.testing.assert_allclose(cells, np.asarray(result.rho_max).reshape(2, 3).T)
    early = np.asarray(result.status) != sj.Status.SUCCESS
    assert early.any() and not early.all()
    (crosses,) = ax.lines
    np.testing.assert_allclose(crosses.get_xdata(), result.axes["rho0"][early])
    assert "stopped before t1" in [t.get_text() for t in fig.legends[0].get_texts()]
    # Values spanning decades get a log colour scale; the energy drift's unit is on its bar.
    decades = dataclasses.replace(
        result, summaries={**result.summaries, "rho_max": 10.0 ** np.arange(6)}
    )
    assert isinstance(plot.sweep_map(decades, "rho_max").axes[0].collections[0].norm, LogNorm)
    assert plot.sweep_map(result, "energy_drift").axes[1].get_ylabel().endswith("(of T0 + |V0|)]")


def _synthetic(axes: dict, units: dict | None = None) -> sj.SweepResult:
    """A SweepResult over the Cartesian product of `axes` (no solve): rho_max = the row index."""
    columns = [c.ravel() for c in np.meshgrid(*axes.values(), indexing="ij")]
    size = columns[0].size
    status = np.where(np.arange(size) % 4 == 3, sj.Status.LIFTOFF, sj.Status.SUCCESS)
    return sj.SweepResult(
        y0=np.zeros((size, 4)), params={}, status=status.astype(np.int8), t_end=np.ones(size),
        final=np.zeros((size, 4)), num_steps=np.full(size, 10), t=None, ys=None,
        summaries={"rho_max": np.arange(size, dtype=float)},
        axes=dict(zip(axes, columns, strict=True)), units=units or {},
    )  # fmt: skip


def test_each_model_names_the_units_of_its_parameters():
    """By dimensional analysis: z = a (rho - h)^n makes a m^(1-n); z = (a x^2 + b y^2) / 2 makes
    a and b 1/m; a height map's heights are m; a turning rate rad/s; k and mu are pure numbers."""
    polar = sj.RollingSphere(sj.PowerSurface(1.0, 0.0, 2.0)).parameter_units()
    assert polar["surface.a"] == "m^(1-n)" and polar["surface.h"] == "m" and polar["k"] == "1"
    assert polar["g"] == "m/s^2" and polar["m"] == "kg" and "radius" not in polar
    turning = sj.RollingBall(sj.Rotating(sj.Paraboloid(1.0, -2.0), 1.0), radius=0.1)
    units = turning.parameter_units()
    assert units["surface.surface.a"] == units["surface.surface.b"] == "1/m"
    assert units["surface.omega"] == "rad/s" and units["radius"] == "m"
    revolution = sj.RollingBall(sj.Revolution(sj.PowerSurface(1.0, 0.0, 2.0))).parameter_units()
    assert revolution["surface.profile.a"] == "m^(1-n)"
    field = sj.RollingBall(sj.HeightField(lambda x, y, p: p * x**2, 0.3)).parameter_units()
    assert "surface.params" not in field  # the user's own parameter: no unit known
    assert set(units) <= set(sj.parameter_paths(turning))


def test_sweep_map_lays_out_one_two_or_three_axes_with_units_on_every_axis():
    # One axis: a line; the outcome words on its value axis.
    line = plot.sweep_map(_synthetic({"x0": np.linspace(-1, 1, 8)}))
    assert_readable(line)
    assert line.axes[0].get_xlabel() == "$x_0$ [m]" and line.axes[0].get_ylabel() == "outcome"
    assert [t.get_text() for t in line.axes[0].get_yticklabels()] == ["lifts off", "reaches t1"]
    line = plot.sweep_map(_synthetic({"ydot0": np.linspace(-1, 1, 8)}), "rho_max")
    np.testing.assert_allclose(line.axes[0].collections[0].get_offsets()[:, 1], np.arange(8))
    assert line.axes[0].get_xlabel() == r"$\dot y_0$ [m/s]"
    # Three axes: facets over the third, its value and unit in each title, one colour bar.
    axes = {"k": [0.2, 0.4, 0.6], "surface.omega": [1.0, 2.0], "surface.a": [0.5, 1.0, 2.0]}
    # The units a sweep carries (its model's `parameter_units`, as `sj.sweep` records them).
    units = {"k": "1", "surface.omega": "rad/s", "surface.a": "m^(1-n)"}
    facets = plot.sweep_map(_synthetic(axes, units), "rho_max")
    assert_readable(facets)
    panels = [ax for ax in facets.axes if ax.get_visible()][:3]
    assert [ax.get_title() for ax in panels] == [
        f"surface.a = {a:.4g} [m$^{{1-n}}$]" for a in axes["surface.a"]
    ]
    assert panels[0].get_xlabel() == "k [1]" and panels[0].get_ylabel() == "surface.omega [rad/s]"
    # A parameter of unknown unit reads [?], or the unit the caller gives.
    unknown = _synthetic({"surface.params": [1.0, 2.0], "x0": [0.0, 1.0]})
    assert plot.sweep_map(unknown).axes[0].get_xlabel() == "surface.params [?]"
    given = plot.sweep_map(unknown, units={"surface.params": "m^-1"})
    assert given.axes[0].get_xlabel() == "surface.params [m$^{-1}$]"
    # Rows that are not a full grid are drawn as a scatter.
    scattered = dataclasses.replace(unknown, axes={"x0": np.arange(4.0), "y0": np.arange(4.0) ** 2})
    assert len(plot.sweep_map(scattered, "rho_max").axes[0].collections[0].get_offsets()) == 4
    with pytest.raises(ValueError, match="up to three swept axes"):
        plot.sweep_map(_synthetic({name: [0.0, 1.0] for name in ("x0", "y0", "k", "m")}))


def test_sweep_plot_field_must_name_a_summary_in_one_line(capsys, tmp_path):
    config = str(pathlib.Path(__file__).parents[1] / "examples" / "separatrix_sweep.toml")
    plot_path = str(tmp_path / "map.png")
    assert cli.main(["sweep", config, "--plot", plot_path, "--plot-field", "rho_maxx"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--plot-field rho_maxx: not a summary; one of t_end" in err


def test_every_figure_is_readable(traj):
    kinds = [plot.orbit_xy, plot.coordinates, plot.energies, plot.normal_force]
    for fig in [kind(traj) for kind in kinds] + [plot.trajectory_3d(traj, resolution=20)]:
        assert_readable(fig)
    case = sj.cases.special_case(1)
    assert_readable(plot.effective_potential(case.model, case.y0))
    ls = np.array([3.0, 10.0, 30.0])
    assert_readable(plot.keplerian_deviation(ls, 1 / ls**4, 2 / ls**4, 1.01 / ls**4))


def test_the_checks_catch_overlapping_ticks_and_a_legend_over_data():
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1.5, 1.5))
    ax = fig.add_subplot()
    ax.plot(np.linspace(-1e6, 1e6, 50), np.linspace(0, 1, 50), label="a line")
    ax.set_xticks(np.linspace(-1e6, 1e6, 9))
    ax.legend(loc="center")
    _drawn(fig)
    assert overlapping_tick_labels(fig) and legends_over_data(fig)
    # A 3-D axes with matplotlib's default ticks: "-1.00-0.75-0.50" along x, as trajectory_3d had.
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    grid_x, grid_y = np.meshgrid(np.linspace(-1, 1, 9), np.linspace(-0.5, 0.5, 9))
    ax.plot_surface(grid_x, grid_y, grid_x**2 - grid_y**2)
    assert ("\N{MINUS SIGN}1.00", "\N{MINUS SIGN}0.75") in overlapping_tick_labels(_drawn(fig))


def test_surfaces_are_shaded_in_colour_and_animations_are_wide_and_small(tmp_path, traj):
    fig = _drawn(plot.trajectory_3d(traj, resolution=20))
    colours = fig.axes[0].collections[0].get_facecolor()[:, :3]
    assert np.ptp(colours, axis=1).max() > 0.3  # not grey: red, green and blue differ
    path = tmp_path / "short.gif"
    with pytest.warns(UserWarning, match=r"animate shows t = 0 to .* of a run to 10 s"):
        last = plot.animate(traj, path, frames=4)
    assert np.ptp(last.axes[0].collections[0].get_facecolor()[:, :3], axis=1).max() > 0.3
    with Image.open(path) as gif:
        assert gif.size[0] >= 600 and gif.n_frames == 4
    assert path.stat().st_size < 5_000_000

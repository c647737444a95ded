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

"""Matplotlib figures of a Trajectory: the x-y orbit (Figs. 4-7) and the 3-D path (Figs. 8-14)."""

import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib.figure import Figure

from ._trajectory import Trajectory


def _finite(traj: Trajectory, *fields: str) -> list[np.ndarray]:
    """The named sample fields of an unbatched trajectory, up to t_end (NaN samples dropped)."""
    if traj.batched:
        raise ValueError("plotting takes one trajectory; index a batch first (e.g. traj.ys[i]).")
    arrays = [np.asarray(getattr(traj, name)) for name in fields]
    keep = np.all([np.isfinite(a) for a in arrays], axis=0)
    return [a[keep] for a in arrays]


def orbit_xy(traj: Trajectory, title: str | None = None) -> Figure:
    """The path in the x-y plane, like the paper's Figs. 4-7. Returns the figure."""
    x, y = _finite(traj, "x", "y")
    fig = Figure(figsize=(5, 5))
    ax = fig.add_subplot()
    ax.plot(x, y, lw=0.8)
    ax.plot(x[:1], y[:1], "o", color="C3", label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel(r"$x(t) = \rho\cos\varphi$ [m]")
    ax.set_ylabel(r"$y(t) = \rho\sin\varphi$ [m]")
    ax.set_title(title or f"x-y orbit, t = {float(traj.t_end):.4g} s")
    ax.legend(loc="upper right")
    return fig


def trajectory_3d(traj: Trajectory, title: str | None = None, resolution: int = 60) -> Figure:
    """The path drawn on the shaded surface, like the paper's Figs. 8-14. Returns the figure."""
    x, y, z, rho = _finite(traj, "x", "y", "z", "rho")
    surface = traj.model.surface
    radii = np.linspace(rho.min(), rho.max(), resolution)
    heights = np.asarray(jnp.vectorize(surface.height)(jnp.asarray(radii)))
    angles = np.linspace(0, 2 * np.pi, resolution)
    grid_r, grid_a = np.meshgrid(radii, angles)
    fig = Figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot_surface(
        grid_r * np.cos(grid_a),
        grid_r * np.sin(grid_a),
        np.broadcast_to(heights, grid_r.shape),
        cmap=matplotlib.colormaps["viridis"],
        alpha=0.35,
        linewidth=0,
    )
    ax.plot(x, y, z, color="C3", lw=0.8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title or f"trajectory on the surface, t = {float(traj.t_end):.4g} s")
    return fig


def keplerian_deviation(
    ls, precession, period_error, measured_precession=None, measured_period_error=None
) -> Figure:
    """How Keplerian the gravity well is: |precession| and |period error| against l (eq. 40).

    **Arguments:** `ls`, the periapses in units of sqrt(GM/g); `precession` (rad per radial
    period) and `period_error` (relative to Kepler's third law) from quadrature; optionally the
    same measured by integration, drawn as markers. Returns the figure.
    """
    fig = Figure(figsize=(6, 4.5))
    ax = fig.add_subplot()
    ax.loglog(ls, np.abs(precession), "-", color="C0", label="precession per orbit [rad]")
    ax.loglog(ls, np.abs(period_error), "-", color="C1", label="|T / T_Kepler - 1|")
    if measured_precession is not None:
        ax.loglog(ls, np.abs(measured_precession), "o", color="C0", label="precession, integrated")
    if measured_period_error is not None:
        ax.loglog(ls, np.abs(measured_period_error), "s", color="C1", label="period, integrated")
    ax.set_xlabel(r"$l = \rho_{min} / \sqrt{GM/g}$")
    ax.set_ylabel("deviation from Kepler")
    ax.set_title("the gravity well z = -GM/(g rho): how Keplerian")
    ax.legend()
    return fig

"""Matplotlib figures: the paper's figure types, the effective potential, sweeps, fits, animations.

Every function returns a `matplotlib.figure.Figure` (no pyplot state), with labelled axes and SI
units: the x-y orbit (Figs. 4-7), the 3-D path on the shaded surface (Figs. 8-14), coordinates
and rates against time (Figs. 15-16), energies (Fig. 29), the normal force (Figs. 30-31).
"""

import shutil

import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib import animation
from matplotlib.figure import Figure

from . import analysis
from ._status import Status
from ._trajectory import Trajectory
from ._types import STATE_NAMES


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


def coordinates(traj: Trajectory, title: str | None = None) -> Figure:
    """rho, rhodot, phi and phidot against time, like the paper's Figs. 15-16."""
    t, *values = _finite(traj, "t", *STATE_NAMES)
    labels = (r"$\rho$ [m]", r"$\dot\rho$ [m/s]", r"$\varphi$ [rad]", r"$\dot\varphi$ [rad/s]")
    fig = Figure(figsize=(8, 6), layout="constrained")
    axes = fig.subplots(2, 2, sharex=True)
    for ax, value, label in zip(axes.flat, values, labels, strict=True):
        ax.plot(t, value, lw=0.8)
        ax.set_ylabel(label)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title or "coordinates and rates")
    return fig


def energies(traj: Trajectory, title: str | None = None) -> Figure:
    """Kinetic, potential and total energy against time, like the paper's Fig. 29."""
    t, kinetic, potential, total = _finite(
        traj, "t", "kinetic_energy", "potential_energy", "energy"
    )
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(t, kinetic, label="kinetic T")
    ax.plot(t, potential, label="potential V")
    ax.plot(t, total, "k", lw=1.5, label="total E = T + V")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("energy [J]")
    ax.set_title(title or "energies")
    ax.legend()
    return fig


def normal_force(traj: Trajectory, title: str | None = None) -> Figure:
    """The normal force N (physical) and the paper's eq. (61) against time (Figs. 30-31)."""
    t, physical, paper = _finite(traj, "t", "normal_force", "normal_force_paper")
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(t, physical, label="N = m (a.n + g n_z)")
    ax.plot(t, paper, "--", label="paper's eq. (61)")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("normal force [N]")
    ax.set_title(title or "normal force (lift-off where N < 0)")
    ax.legend()
    return fig


def effective_potential(model, y0, title: str | None = None, num: int = 400) -> Figure:
    """V_eff(rho) (eq. 31) with the orbit's energy and its turning points (frictionless)."""
    y0 = jnp.asarray(y0, dtype=float)
    rho_min, rho_max = (float(x) for x in analysis.turning_points(model, y0))
    energy = float(model.energy(y0))
    turning = [r for r in (rho_min, rho_max) if np.isfinite(r)]
    inner = max(float(model.surface.inner_edge()), 0.0)
    near, far = min(turning + [float(y0[0])]), max(turning + [float(y0[0])])
    rho = np.linspace(inner + 0.3 * (near - inner), 1.5 * far, num)
    potential = np.asarray(analysis.effective_potential(model, rho, model.angular_momentum(y0)))
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(rho, potential, label=r"$V_{eff}(\rho)$, eq. (31)")
    ax.axhline(energy, color="C3", lw=1, label=f"E = {energy:.4g} J")
    ax.plot(turning, [energy] * len(turning), "o", color="C3", label="turning points")
    bottom = np.nanmin(potential[np.isfinite(potential)])
    ax.set_ylim(bottom - 0.1 * abs(energy - bottom), energy + 0.6 * abs(energy - bottom))
    ax.set_xlabel(r"$\rho$ [m]")
    ax.set_ylabel("energy [J]")
    ax.set_title(title or f"effective potential, turning points at {rho_min:.4g}, {rho_max:.4g} m")
    ax.legend()
    return fig


def sweep_map(
    x, y, result, title: str | None = None, curves=(), xlabel: str = "x", ylabel: str = "y"
) -> Figure:
    """A sweep over a grid drawn as a map of statuses (colour) with optional curves.

    **Arguments:** `x`, `y`, the grid axes (lengths nx, ny, the sweep built by
    `sj.sweep_grid` with x slowest); `result`, the `SweepResult`; `curves`, (xs, ys, label)
    triples drawn on top, e.g. an analytic separatrix; `xlabel`, `ylabel` with units.
    """
    status = np.asarray(result.status).reshape(len(x), len(y)).T
    codes = sorted(set(status.ravel().tolist()))
    index = np.searchsorted(codes, status)
    fig = Figure(figsize=(6, 4.5), layout="constrained")
    ax = fig.add_subplot()
    cmap = matplotlib.colormaps["tab10"].resampled(10)
    mesh = ax.pcolormesh(x, y, index, cmap=cmap, vmin=-0.5, vmax=9.5, shading="nearest")
    mesh.set_array(index.ravel())
    handles = [
        matplotlib.patches.Patch(color=cmap(i), label=Status(code).name)
        for i, code in enumerate(codes)
    ]
    for xs, ys, label in curves:
        (line,) = ax.plot(xs, ys, "k", lw=1.5, label=label)
        handles.append(line)
    ax.legend(handles=handles, loc="best", fontsize="small")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title or "sweep: status of each trajectory")
    return fig


def fit_diagnostics(result, t_obs=None, xy_obs=None, title: str | None = None) -> Figure:
    """A fit's loss history and, given observations, the fitted path over the observed one."""
    fig = Figure(figsize=(10, 4), layout="constrained")
    left, right = fig.subplots(1, 2)
    left.semilogy(np.arange(1, len(result.history) + 1), result.history, "o-", ms=3)
    left.set_xlabel("optimiser step")
    left.set_ylabel("loss")
    left.set_title(result.message)
    if xy_obs is not None:
        from ._integrate import simulate

        traj = simulate(result.model, result.y0, float(t_obs[-1]), num_points=2000)
        xy_obs = np.asarray(xy_obs)
        right.plot(xy_obs[:, 0], xy_obs[:, 1], ".", ms=3, label="observed")
        right.plot(np.asarray(traj.x), np.asarray(traj.y), lw=0.8, label="fitted")
        right.set_aspect("equal", adjustable="datalim")
        right.set_xlabel("x [m]")
        right.set_ylabel("y [m]")
        right.legend()
    else:
        values = {k: np.ravel(v) for k, v in result.values.items()}
        right.axis("off")
        text = "\n".join(f"{k} = {', '.join(f'{x:.6g}' for x in v)}" for k, v in values.items())
        right.text(0.0, 0.5, text, family="monospace", va="center")
    fig.suptitle(title or "fit")
    return fig


def animate(traj: Trajectory, path, frames: int = 120, fps: int = 24) -> Figure:
    """Animate the sphere rolling on the surface into `path` (.gif by pillow, .mp4 by ffmpeg).

    **Returns:** the figure of the last frame. Raises ValueError for an MP4 without ffmpeg.
    """
    path = str(path)
    if path.endswith(".mp4"):
        if shutil.which("ffmpeg") is None:
            raise ValueError("MP4 needs ffmpeg on the PATH; write a .gif instead.")
        writer = animation.FFMpegWriter(fps=fps)
    elif path.endswith(".gif"):
        writer = animation.PillowWriter(fps=fps)
    else:
        raise ValueError(f"animate writes .gif or .mp4, got {path!r}.")
    fig = trajectory_3d(traj)
    ax = fig.axes[0]
    x, y, z = _finite(traj, "x", "y", "z")
    (ball,) = ax.plot(x[:1], y[:1], z[:1], "o", color="k", ms=8)
    picks = np.linspace(0, len(x) - 1, frames).astype(int)

    def update(i):
        j = picks[i]
        ball.set_data_3d(x[j : j + 1], y[j : j + 1], z[j : j + 1])
        return (ball,)

    animation.FuncAnimation(fig, update, frames=frames, blit=False).save(path, writer=writer)
    return fig

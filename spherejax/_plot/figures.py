"""Matplotlib figures: the paper's figure types, the effective potential, sweeps, fits, animations.

Every function returns a `matplotlib.figure.Figure` (no pyplot state), with labelled axes and SI
units: the x-y orbit (Figs. 4-7), the 3-D path on the shaded surface (Figs. 8-14), coordinates
and rates against time (Figs. 15-16), energies (Fig. 29), the normal force (Figs. 30-31).
"""

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib.figure import Figure

from .._analysis import orbits as analysis
from .._core.status import NUMERICAL_FAILURES, Status
from .._solve.trajectory import Trajectory
from .._surfaces.rotating import Rotating


def _finite(traj: Trajectory, *fields: str) -> list[np.ndarray]:
    """The named sample fields of an unbatched trajectory, up to t_end (NaN samples dropped)."""
    if traj.batched:
        raise ValueError("plotting takes one trajectory; index a batch first (e.g. traj.ys[i]).")
    arrays = [np.asarray(getattr(traj, name)) for name in fields]
    keep = np.all([np.isfinite(a) for a in arrays], axis=0)
    return [a[keep] for a in arrays]


def status_line(traj: Trajectory) -> str:
    """What the solve did, for a title: "falls in at t = 13.50 s", "t = 0 to 400 s", ..."""
    status, t_end = Status(int(traj.status)), float(traj.t_end)
    if status == Status.SUCCESS:
        return f"t = {float(traj.t[0]):.4g} to {t_end:.4g} s"
    words = status.name if status in NUMERICAL_FAILURES else traj.model.outcome_words[status]
    return f"{words} at t = {t_end:.4g} s"


def _title(ax, traj: Trajectory, title: str | None, default: str) -> None:
    ax.set_title(f"{title or default}\n{status_line(traj)}", fontsize="medium")


def _start_and_end(ax, traj: Trajectory, *coords: np.ndarray) -> None:
    """Mark the first and last samples, with a legend below the axes (never over the path)."""
    ax.plot(*(c[:1] for c in coords), "o", color="C2", ms=6, label="start", zorder=3)
    end = "end" if int(traj.status) == Status.SUCCESS else status_line(traj).split(" at ")[0]
    ax.plot(*(c[-1:] for c in coords), "X", color="C3", ms=7, label=end, zorder=3)


def orbit_xy(traj: Trajectory, title: str | None = None) -> Figure:
    """The path in the x-y plane, like the paper's Figs. 4-7, with its start, its end and what
    ended it in the title. Returns the figure."""
    x, y = _finite(traj, "x", "y")
    fig = Figure(figsize=(5, 5.6), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(x, y, lw=0.8, color="C0")
    _start_and_end(ax, traj, x, y)
    ax.set_aspect("equal", adjustable="datalim")
    polar = traj.model.polar
    ax.set_xlabel(r"$x = \rho\cos\varphi$ [m]" if polar else "x of the centre [m]")
    ax.set_ylabel(r"$y = \rho\sin\varphi$ [m]" if polar else "y of the centre [m]")
    _title(ax, traj, title, "x-y orbit")
    fig.legend(loc="outside lower center", ncols=2, frameon=False)
    return fig


def _surface_patch(traj: Trajectory, resolution: int, angle: float = 0.0):
    """The surface around the path: a ring about the axis for the paper's model, a rectangle
    about the contact points for a ball (NaN off the surface's domain); a turning surface as it
    is when it has turned by `angle`."""
    if traj.model.polar:
        return _surface_ring(traj, _finite(traj, "rho")[0], resolution)
    surface = traj.model.surface
    surface = surface.at(jnp.asarray(angle, float)) if isinstance(surface, Rotating) else surface
    contact = np.asarray(traj.contact)[:, :2]
    contact = contact[np.all(np.isfinite(contact), axis=1)]
    low, high = contact.min(axis=0), contact.max(axis=0)
    pad = np.maximum(0.15 * (high - low), 0.1 * np.max(np.abs(contact)) + 1e-12)
    axes = [
        np.linspace(lo - p, hi + p, resolution) for lo, hi, p in zip(low, high, pad, strict=True)
    ]
    grid_x, grid_y = np.meshgrid(*axes)
    heights = jax.vmap(jax.vmap(surface.prepared().height))(
        jnp.asarray(grid_x), jnp.asarray(grid_y)
    )
    return grid_x, grid_y, np.asarray(heights)


def _surface_ring(traj: Trajectory, rho: np.ndarray, resolution: int):
    """The surface around the path: a ring wide enough to see even for a short path."""
    surface = traj.model.surface
    low, high = float(rho.min()), float(rho.max())
    pad = max(0.15 * (high - low), 0.25 * high)
    inner = max(float(surface.inner_edge()), 0.0)
    radii = np.linspace(max(low - pad, inner + 1e-3 * high), high + pad, resolution)
    heights = np.asarray(jnp.vectorize(surface.height)(jnp.asarray(radii)))
    angles = np.linspace(0, 2 * np.pi, resolution)
    grid_r, grid_a = np.meshgrid(radii, angles)
    return grid_r * np.cos(grid_a), grid_r * np.sin(grid_a), np.broadcast_to(heights, grid_r.shape)


def trajectory_3d(traj: Trajectory, title: str | None = None, resolution: int = 60) -> Figure:
    """The path drawn on the surface shaded by height (with a colour bar), like the paper's
    Figs. 8-14. Returns the figure."""
    x, y, z = _finite(traj, "x", "y", "z")
    fig = Figure(figsize=(6.4, 5.2), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    shaded = ax.plot_surface(
        *_surface_patch(traj, resolution), cmap=matplotlib.colormaps["viridis"],
        alpha=0.45, linewidth=0, antialiased=False,
    )  # fmt: skip
    ax.plot(x, y, z, color="C3", lw=1.0)
    _start_and_end(ax, traj, x, y, z)
    label_3d(ax)
    _title(ax, traj, title, "path on the surface")
    fig.colorbar(shaded, ax=ax, shrink=0.6, pad=0.08, label="height z [m]")
    fig.legend(loc="outside lower center", ncols=2, frameon=False)
    return fig


def label_3d(ax, count: int = 4) -> None:
    """Label a 3-D axes "x [m]", "y [m]", "z [m]" with at most `count` ticks an axis, an axis
    spanning less than 10 cm in mm (less than 0.1 mm in um): short tick labels, which drawn in
    perspective never overlap."""
    for axis, name, limits in zip(
        (ax.xaxis, ax.yaxis, ax.zaxis), "xyz", (ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()),
        strict=True,
    ):  # fmt: skip
        size = max(abs(v) for v in limits)
        unit, scale = ("m", 1.0) if size >= 0.1 else ("mm", 1e3) if size >= 1e-4 else ("um", 1e6)
        axis.set_major_locator(matplotlib.ticker.MaxNLocator(count))
        if scale != 1.0:
            axis.set_major_formatter(
                matplotlib.ticker.FuncFormatter(
                    lambda v, _, s=scale: f"{v * s:.3g}".replace("-", "\N{MINUS SIGN}")
                )
            )
        axis.set_label_text(f"{name} [{unit}]")


def keplerian_deviation(
    ls, precession, period_error, measured_precession=None, measured_period_error=None
) -> Figure:
    """How Keplerian the gravity well is: |precession| and |period error| against l (eq. 40).

    **Arguments:** `ls`, the periapses in units of sqrt(GM/g); `precession` (rad per radial
    period) and `period_error` (relative to Kepler's third law) from quadrature; optionally the
    same measured by integration, drawn as markers. Returns the figure.
    """
    fig = Figure(figsize=(6, 4.8), layout="constrained")
    ax = fig.add_subplot()
    ax.loglog(ls, np.abs(precession), "-", color="C0", label="precession per orbit [rad]")
    ax.loglog(ls, np.abs(period_error), "-", color="C1", label="|T / T_Kepler - 1|")
    if measured_precession is not None:
        ax.loglog(ls, np.abs(measured_precession), "o", color="C0", label="precession, integrated")
    if measured_period_error is not None:
        ax.loglog(ls, np.abs(measured_period_error), "s", color="C1", label="period, integrated")
    ax.set_xlabel(r"$l = \rho_{min} / \sqrt{GM/g}$ [1]")
    ax.set_ylabel("deviation from Kepler [1]")
    ax.set_title("the gravity well z = -GM/(g rho): how Keplerian")
    fig.legend(loc="outside lower center", ncols=2, frameon=False, fontsize="small")
    return fig


STATE_LABELS = {
    "rho": r"$\rho$ [m]",
    "rhodot": r"$\dot\rho$ [m/s]",
    "phi": r"$\varphi$ [rad]",
    "phidot": r"$\dot\varphi$ [rad/s]",
    "x": "contact x [m]",
    "xdot": r"$\dot x$ [m/s]",
    "y": "contact y [m]",
    "ydot": r"$\dot y$ [m/s]",
    "spin": r"spin $r\,\omega\cdot\hat n$ [m/s]",
    "surface_angle": r"surface's angle $\theta$ [rad]",
}
LAB_STATE_LABELS = {name: f"centre {name} [m]" for name in "xyz"}
LAB_STATE_LABELS |= {f"v{axis}": f"$v_{axis}$ [m/s]" for axis in "xyz"}
LAB_STATE_LABELS |= {f"w{axis}": rf"$\omega_{axis}$ [rad/s]" for axis in "xyz"}
"""The labels of a lab-frame state (the centre, its velocity, the angular velocity)."""


def coordinates(traj: Trajectory, title: str | None = None) -> Figure:
    """The state against time: rho, rhodot, phi and phidot like the paper's Figs. 15-16, a
    ball's contact x, xdot, y, ydot (a marble's spin below them), or a `ContactBall`'s centre,
    velocity and angular velocity."""
    _finite(traj, "t")  # one trajectory only
    states = np.asarray(traj.ys)
    keep = np.all(np.isfinite(states), axis=1)
    t, values = np.asarray(traj.t)[keep], states[keep].T
    names = traj.model.state_names
    table = LAB_STATE_LABELS if "vx" in names else STATE_LABELS
    labels = [table.get(name, name) for name in names]
    rows = (len(labels) + 1) // 2
    fig = Figure(figsize=(8, 3 * rows), layout="constrained")
    axes = fig.subplots(rows, 2, sharex=True, squeeze=False)
    for ax, value, label in zip(axes.flat, values, labels, strict=False):
        ax.plot(t, value, lw=0.8)
        ax.set_ylabel(label)
    for ax in axes.flat[len(labels) :]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if len(labels) % 2:
        axes[-2, 1].xaxis.set_tick_params(labelbottom=True)
        axes[-2, 1].set_xlabel("t [s]")
    fig.suptitle(f"{title or 'coordinates and rates'}\n{status_line(traj)}", fontsize="medium")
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
    _title(ax, traj, title, "energies")
    fig.legend(loc="outside lower center", ncols=3, frameon=False)
    return fig


def normal_force(traj: Trajectory, title: str | None = None) -> Figure:
    """The normal force N (physical) and, where the model has it, the paper's eq. (61) against
    time (Figs. 30-31)."""
    paper = "normal_force_paper" in traj.model.observables
    t, physical, *rest = _finite(traj, "t", "normal_force", *(("normal_force_paper",) * paper))
    fig = Figure(figsize=(6, 4), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(t, physical, label="N = m (a.n + g n_z)")
    for values in rest:
        ax.plot(t, values, "--", label="paper's eq. (61)")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("normal force [N]")
    _title(ax, traj, title, "normal force (lift-off where N < 0)")
    fig.legend(loc="outside lower center", ncols=2, frameon=False)
    return fig


def effective_potential(model, y0, title: str | None = None, num: int = 400) -> Figure:
    """V_eff(rho) (eq. 31) with the orbit's energy and its turning points (frictionless).

    **Arguments:** `model`, the rubber model in polar coordinates (`sj.RollingSphere`); `y0`,
    its state. Raises ValueError for any other model (a marble's L_z is not conserved).
    """
    if not model.polar or model.has_spin:
        raise ValueError(
            "effective_potential needs the rubber model in polar coordinates, "
            f"sj.RollingSphere(profile, rolling='rubber'); this {type(model).__name__} has the "
            f"state {', '.join(model.state_names)}."
        )
    y0 = jnp.asarray(y0, dtype=float)
    rho_min, rho_max = (float(x) for x in analysis.turning_points(model, y0))
    energy = float(model.energy(y0))
    turning = [r for r in (rho_min, rho_max) if np.isfinite(r)]
    inner = max(float(model.surface.inner_edge()), 0.0)
    start = float(model.polar_state(y0)[0])
    near, far = min(turning + [start]), max(turning + [start])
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
    fig.legend(loc="outside lower center", ncols=3, frameon=False)
    return fig


def _fitted_path(ax, result, t_end: float, label: str):
    from .._solve.simulate import simulate_to_end

    traj = simulate_to_end(result.model, result.y0, t_end, num_points=4000)
    x, y = _finite(traj, "x", "y")
    polar = np.asarray(traj.polar)  # the contact point's (rho, rhodot, phi, phidot)
    keep = np.all(np.isfinite(polar), axis=1)
    ax.plot(x, y, lw=1.0, color="C0", label=label)
    return polar[keep, 0], polar[keep, 2]


def fit_diagnostics(
    result, t_obs=None, xy_obs=None, title: str | None = None, target=None
) -> Figure:
    """A fit's loss history (with the fitted values) beside the fitted path over the observed
    one (`t_obs`, `xy_obs`) or over the target Kepler ellipse (`target`, a `KeplerOrbit`)."""
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    left, right = fig.subplots(1, 2)
    left.semilogy(np.arange(1, len(result.history) + 1), result.history, "o-", ms=3)
    left.set_xlabel("optimiser step")
    left.set_ylabel("loss")
    left.set_title(result.message, fontsize="small", wrap=True)
    values = {k: np.ravel(v) for k, v in result.values.items()}
    text = "\n".join(f"{k} = {', '.join(f'{x:.6g}' for x in v)}" for k, v in values.items())
    box = {"facecolor": "white", "alpha": 0.8, "edgecolor": "0.8"}
    left.text(0.97, 0.97, text, transform=left.transAxes, family="monospace", fontsize="small",
              ha="right", va="top", bbox=box)  # fmt: skip
    if xy_obs is not None:
        xy_obs = np.asarray(xy_obs)
        _fitted_path(right, result, float(t_obs[-1]), "fitted")
        right.plot(xy_obs[:, 0], xy_obs[:, 1], ".", ms=3, color="C1", label="observed")
        right.set_title("fitted path over the observations", fontsize="medium")
    elif target is not None:
        rho, phi = _fitted_path(right, result, 1.5 * float(target.period), "fitted, 1.5 periods")
        phis = np.linspace(0, 2 * np.pi, 721)
        # An orientation-free target is drawn with its periapsis where the fitted orbit has it.
        turn = float(phi[np.argmin(rho)]) if target.periapsis_angle is None else 0.0
        radius = np.asarray(target.radius(phis - turn))
        right.plot(radius * np.cos(phis), radius * np.sin(phis), "--", color="C1",
                   label="target ellipse")  # fmt: skip
        right.set_title("fitted orbit against the target", fontsize="medium")
    right.set_aspect("equal", adjustable="datalim")
    right.set_xlabel("x [m]")
    right.set_ylabel("y [m]")
    fig.legend(*right.get_legend_handles_labels(), loc="outside lower right", ncols=2,
               fontsize="small", frameon=False)  # fmt: skip
    fig.suptitle(title or "fit")
    return fig

"""animate: the ball rolling on its surface (shaded in colour by height), as a GIF or an MP4.

Frames are spaced so that the motion can be followed (the ball moves at most a fiftieth of the
path's extent per frame at its fastest); a run longer than the frames can cover that way is
animated over its first part, and the call says so in a warning naming the span and the number
of frames that would cover all of it; `whole_run=True` spreads the frames over the whole run.
"""

import math
import shutil
import warnings

import matplotlib
import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from PIL import Image

from .._solve.trajectory import Trajectory
from .figures import _finite, _surface_patch, label_3d

WIDTH_INCHES, HEIGHT_INCHES, DPI = 6.4, 5.6, 100
"""640 x 560 pixels a frame."""


def _frame_step(traj: Trajectory) -> float:
    """The time between frames at which the ball moves a fiftieth of the path's extent at its
    fastest."""
    t, x, y, z = _finite(traj, "t", "x", "y", "z")
    speeds = np.sqrt(np.diff(x) ** 2 + np.diff(y) ** 2 + np.diff(z) ** 2) / np.diff(t)
    extent = max(np.ptp(x), np.ptp(y), 1e-300)
    return extent / (50 * max(float(np.max(speeds, initial=0.0)), 1e-300))


def _frame_times(traj: Trajectory, frames: int) -> np.ndarray:
    """Evenly spaced frame times close enough to follow the motion (`_frame_step`): a long run
    is animated over its first part, a short one over all of it."""
    t = _finite(traj, "t")[0]
    return np.linspace(t[0], min(t[-1], t[0] + (frames - 1) * _frame_step(traj)), frames)


def _say_span(traj: Trajectory, times: np.ndarray) -> None:
    """Warn when the frames cover less than the whole run, naming the span they show."""
    t = _finite(traj, "t")[0]
    if times[-1] < t[-1] - 1e-9 * max(abs(t[-1]), 1.0):
        needed = math.ceil((t[-1] - t[0]) / _frame_step(traj)) + 1
        warnings.warn(
            f"animate shows t = {times[0]:.4g} to {times[-1]:.4g} s of a run to {t[-1]:.4g} s "
            f"(frames that follow the motion); frames={needed} would cover all of it.",
            UserWarning,
            stacklevel=3,
        )


def _write_gif(fig: Figure, path: str, frames: int, fps: int, update) -> None:
    """Draw each frame and write them as a GIF with one palette and no dithering, so that a
    frame differs from the last only where something moved (and the file stays small)."""
    canvas = FigureCanvasAgg(fig)

    def frame(i):
        update(i)
        canvas.draw()
        return Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3])

    end, start = frame(frames - 1), frame(0)  # the colours of both ends make the palette
    both = Image.fromarray(np.concatenate([np.asarray(start), np.asarray(end)]))
    palette = both.quantize(colors=255, dither=Image.Dither.NONE)
    images = [start.quantize(palette=palette, dither=Image.Dither.NONE)]
    for i in range(1, frames):
        images.append(frame(i).quantize(palette=palette, dither=Image.Dither.NONE))
    images[0].save(
        path, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0
    )


def _write_mp4(fig: Figure, path: str, frames: int, fps: int, update) -> None:
    writer = animation.FFMpegWriter(fps=fps)
    with writer.saving(fig, path, dpi=fig.dpi):
        for i in range(frames):
            update(i)
            writer.grab_frame()


def animate(
    traj: Trajectory, path, frames: int = 150, fps: int = 25, *, whole_run: bool = False
) -> Figure:
    """Animate the sphere rolling on the surface into `path` (.gif, or .mp4 by ffmpeg),
    640 px wide, the surface shaded in colour by height, each frame's time in its title.

    By default frames follow the motion (see `_frame_times`): a run longer than `frames` of
    them can cover is animated over its first part, with a warning naming that span and the
    `frames` that would cover the whole run. `whole_run=True` spreads the frames evenly over
    the whole run instead (a long run then jumps between frames).

    **Returns:** the figure of the last frame. Raises ValueError for an MP4 without ffmpeg.
    """
    path = str(path)
    if path.endswith(".mp4") and shutil.which("ffmpeg") is None:
        raise ValueError("MP4 needs ffmpeg on the PATH; write a .gif instead.")
    if not path.endswith((".gif", ".mp4")):
        raise ValueError(f"animate writes .gif or .mp4, got {path!r}.")
    t, x, y, z = _finite(traj, "t", "x", "y", "z")
    if whole_run:
        times = np.linspace(t[0], t[-1], frames)
    else:
        times = _frame_times(traj, frames)
        _say_span(traj, times)
    fig = Figure(figsize=(WIDTH_INCHES, HEIGHT_INCHES), dpi=DPI, layout="constrained")
    ax = fig.add_subplot(projection="3d")
    moving = "surface_angle" in traj.model.state_names
    if moving:
        angle = _finite(traj, "t", "x", "y", "z", "surface_angle")[4]
        angles = np.interp(times, t, angle)
    patch = _surface_patch(traj, 30)
    shade = {"cmap": matplotlib.colormaps["viridis"], "alpha": 0.55, "linewidth": 0}
    shade["norm"] = Normalize(np.nanmin(patch[2]), np.nanmax(patch[2]))
    sheet = [ax.plot_surface(*patch, **shade)]
    fig.colorbar(sheet[0], ax=ax, shrink=0.6, pad=0.1, label="height z [m]")
    keep = t <= times[-1]
    ax.plot(x[keep], y[keep], z[keep], color="C0", lw=0.6, alpha=0.5)
    (trail,) = ax.plot([], [], [], color="C3", lw=1.5)
    (ball,) = ax.plot([], [], [], "o", color="k", ms=7)
    label_3d(ax)
    position = [np.interp(times, t, c) for c in (x, y, z)]

    def update(i):
        if moving:  # the surface turns under the ball
            sheet.pop().remove()
            sheet.append(ax.plot_surface(*_surface_patch(traj, 30, angles[i]), **shade))
        start = max(0, i - 15)
        trail.set_data_3d(*(c[start : i + 1] for c in position))
        ball.set_data_3d(*(c[i : i + 1] for c in position))
        ax.set_title(f"t = {times[i]:.2f} s of {t[-1]:.4g} s", fontsize="medium")

    # Lay the figure out once, on the first frame, and keep that layout (titles of one width):
    # with a layout engine, every frame is laid out and drawn twice, which took twice as long.
    update(0)
    fig.draw_without_rendering()
    fig.set_layout_engine(None)
    (_write_gif if path.endswith(".gif") else _write_mp4)(fig, path, frames, fps, update)
    update(frames - 1)
    return fig

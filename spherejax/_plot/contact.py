"""The figure of a ball that rolls, slides, flies and bounces: its path coloured by mode, with a
marker at every transition, and its energy balance."""

import numpy as np
from matplotlib.figure import Figure

from .._core.modes import ContactEvent, Mode
from .._solve.trajectory import Trajectory
from .figures import _finite, _title

MODE_COLOURS = {Mode.ROLLING: "C0", Mode.SLIDING: "C1", Mode.FLYING: "C2"}
EVENT_MARKERS = {ContactEvent.LIFTOFF: "^", ContactEvent.IMPACT: "v", ContactEvent.SLIP: "s",
                 ContactEvent.GRIP: "o"}  # fmt: skip


def _by_mode(ax, x: np.ndarray, y: np.ndarray, mode: np.ndarray) -> None:
    """x, y as one line per run of equal modes, each in its mode's colour (labelled once)."""
    labelled = set()
    edges = np.flatnonzero(np.diff(mode)) + 1
    for start, stop in zip(np.r_[0, edges], np.r_[edges, len(mode)], strict=True):
        kind = Mode(int(mode[start]))
        end = min(stop + 1, len(mode))  # join the runs
        label = None if kind in labelled else kind.name.lower()
        labelled.add(kind)
        ax.plot(x[start:end], y[start:end], lw=1.2, color=MODE_COLOURS[kind], label=label)


def _events(ax, traj: Trajectory, axes: tuple[int | str, int | str]) -> None:
    """A marker at each transition, at the state after it (`axes`: state indices or "t")."""
    events = traj.contact_events
    kinds, times, states = (np.asarray(a) for a in (events.kind, events.t, events.state))
    labelled = set()
    for kind, t, state in zip(kinds, times, states, strict=True):
        if kind < 0:
            continue
        event = ContactEvent(int(kind))
        x, y = (t if a == "t" else state[a] for a in axes)
        label = None if event in labelled else event.name.lower()
        labelled.add(event)
        ax.plot([x], [y], EVENT_MARKERS[event], color="k", ms=5, mfc="none", label=label)


def contact_modes(traj: Trajectory, title: str | None = None) -> Figure:
    """A `ContactBall`'s path from above and its height against time, coloured by mode with a
    marker at each transition, and its energy, energy lost and their sum against time."""
    t, x, y, z, mode = _finite(traj, "t", "x", "y", "z", "mode")
    energy, lost = (np.asarray(v)[np.isin(np.asarray(traj.t), t)] for v in
                    (traj.energy, traj.energy_lost))  # fmt: skip
    fig = Figure(figsize=(11, 4), layout="constrained")
    above, height, balance = fig.subplots(1, 3)
    _by_mode(above, x, y, mode)
    _events(above, traj, (0, 1))
    above.set_aspect("equal", adjustable="datalim")
    above.set(xlabel="x of the centre [m]", ylabel="y of the centre [m]")
    _by_mode(height, t, z, mode)
    _events(height, traj, ("t", 2))
    height.set(xlabel="t [s]", ylabel="z of the centre [m]")
    balance.plot(t, energy, color="C0", label="energy E")
    balance.plot(t, lost, color="C3", label="energy lost")
    balance.plot(t, energy + lost, color="k", ls="--", lw=0.8, label="their sum")
    balance.set(xlabel="t [s]", ylabel="[J]")
    balance.legend(frameon=False, fontsize="small")
    _title(height, traj, title, "contact modes")
    handles, labels = height.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), frameon=False)
    return fig

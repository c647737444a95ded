"""`spherejax reproduce`: every special case and elliptic orbit of the paper, figures and audit.

Each run simulates one preset, draws the paper's figure types for it, and adds a row to
`summary.md`: status, time reached, rho range, energy drift (or energy lost, with drag), the
audit's verdict (docs/paper-audit.md) and how long its figures took.
"""

import pathlib
import time

import numpy as np

from .._models import cases
from .._solve.simulate import simulate_to_end
from .._solve.trajectory import Trajectory

# Verdicts of docs/paper-audit.md, where the equations and the paper's text or figures differ.
VERDICTS = {
    "special case 1": "bound (rho 0.899-8.615); disagrees with Fig. 4's extent",
    "special case 1a": "bound; agrees",
    "special case 2": "bound; agrees",
    "special case 3": "bound; agrees",
    "special case 4": "bound; agrees (with phidot0 = 0.5)",
    "special case 5": "escapes and lifts off at t = 0.35077 s; the paper says stable",
    "special case 6": "falls in at t = 13.4998 s; the paper says fully stable",
    "special case 7": "falls in at t = 13.4784 s; agrees",
    "elliptic orbit 1": "bound ellipse e = 0.838; agrees",
    "elliptic orbit 2": "bound ellipse e = 0.709 (clockwise); agrees",
    "elliptic orbit 3": "bound ellipse e = 0.867; agrees with G = 6e-11",
    "elliptic orbit 4": "near-circular e = 0.0085; agrees",
    "elliptic orbit 5": "bound ellipse e = 0.636; agrees",
    "elliptic orbit 6": "bound ellipse e = 0.603; the paper's drift is not in the equations",
}


def trajectory_summary(traj: Trajectory) -> dict:
    """Status, time reached, steps, the range of the contact's distance rho from the vertical
    axis and the largest relative change of E (the model's own summaries, as in a sweep) and of
    L_z."""
    lz = np.asarray(traj.angular_momentum)
    keep = np.isfinite(lz)
    summary = traj.model.prepared().summaries(traj.ys[0], traj.ys)
    return {
        "status": traj.message,
        "t_end": float(traj.t_end),
        "num_steps": int(traj.num_steps),
        "rho_min": float(summary["rho_min"]),
        "rho_max": float(summary["rho_max"]),
        "energy_drift_relative": float(summary["energy_drift"]),
        "angular_momentum_drift_relative": float(
            np.max(np.abs(lz[keep] - lz[0])) / (abs(lz[0]) or 1.0)
        ),
    }


def _runs():
    for key in cases.SPECIAL_CASES:
        yield cases.special_case(key), ("orbit_xy", "trajectory_3d")
    for key in cases.DRAG_CASES:
        yield cases.special_case(key, friction=True), ("orbit_xy", "energies", "normal_force")
    for orbit in cases.ELLIPTIC_ORBITS:
        yield cases.elliptic_orbit(orbit), ("orbit_xy",)


SAMPLES = 20001
"""Samples per run: enough to resolve case 1's periapsis passages (its phidot peaks) to 1e-3."""


def reproduce(out: str, t_scale: float = 1.0, num_points: int = SAMPLES, echo=print) -> list[dict]:
    """Run every preset for t_scale times its paper duration; write PNGs and summary.md to out.

    Samples are spread evenly up to where each solve stopped (`simulate_to_end`).

    **Returns:** one dict per run (the summary row plus figure names and timings).
    """
    from .._plot import figures as plot  # matplotlib: imported only to draw

    folder = pathlib.Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    extra = {"special case 1": ("coordinates",), "special case 1a": ("effective_potential",)}
    for case, kinds in _runs():
        start = time.perf_counter()
        traj = simulate_to_end(case.model, case.y0, case.t1 * t_scale, num_points=num_points)
        traj.ys.block_until_ready()
        row = {"name": case.name, "t1": case.t1 * t_scale, **trajectory_summary(traj)}
        row["solve_s"] = time.perf_counter() - start
        row["figures"] = {}
        for kind in kinds + extra.get(case.name, ()):
            tic = time.perf_counter()
            stem = case.name.replace("special case ", "case").replace("elliptic orbit ", "orbit")
            path = folder / f"{stem.replace(' with drag', '_drag')}_{kind}.png"
            if kind == "effective_potential":
                fig = plot.effective_potential(case.model, case.y0)
            else:
                fig = getattr(plot, kind)(traj, case.name)
            fig.savefig(path, dpi=120, bbox_inches="tight")
            row["figures"][path.name] = time.perf_counter() - tic
        row["verdict"] = VERDICTS.get(case.name, _drag_verdict(traj))
        rows.append(row)
        echo(f"{case.name}: {row['status']} ({row['solve_s']:.2f} s)")
    (folder / "summary.md").write_text(_markdown(rows, t_scale))
    return rows


def _drag_verdict(traj: Trajectory) -> str:
    energy = np.asarray(traj.energy)
    energy = energy[np.isfinite(energy)]
    rises = np.max(np.diff(energy)) if energy.size > 1 else 0.0
    if rises <= 1e-9 * abs(energy[0]):
        return f"with drag: E falls monotonically, by {energy[0] - energy[-1]:.4g} J"
    return f"with drag: E rises by {rises:.3g} J somewhere: check the solve"


def _markdown(rows: list[dict], t_scale: float) -> str:
    lines = [
        "# spherejax reproduce: the paper's cases and orbits",
        "",
        f"Durations are {t_scale:g} times the longest the paper plots. Energy drift: the "
        "largest |E - E0| over T0 + |V0| (with drag: the energy dissipated). Verdicts: "
        "docs/paper-audit.md.",
        "",
        "| run | status | t reached [s] | rho range [m] | energy drift | verdict | figures (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        status = row["status"].split(":")[0]
        figures = ", ".join(f"{name} ({seconds:.2f})" for name, seconds in row["figures"].items())
        lines.append(
            f"| {row['name']} | {status} | {row['t_end']:.6g} | {row['rho_min']:.6g} - "
            f"{row['rho_max']:.6g} | {row['energy_drift_relative']:.2e} | {row['verdict']} | "
            f"{figures} |"
        )
    return "\n".join(lines) + "\n"

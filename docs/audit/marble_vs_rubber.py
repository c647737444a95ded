"""The rubber ball against the marble for the paper's special cases 1-7 without drag.

For each case: the orbit analysis of both models (the marble started without spin, by Routh's
reduction) and an integration of the marble over the case's span (status, time reached, min N,
largest |spin|). Prints JSON, then the Markdown table of docs/paper-audit.md.

    python docs/audit/marble_vs_rubber.py
"""

import json

import numpy as np

import spherejax as sj


def orbit(model, y0):
    rho_min, rho_max = (float(v) for v in sj.analysis.turning_points(model, y0))
    return {
        "motion": sj.analysis.classify(model, y0).name,
        "rho_min": rho_min,
        "rho_max": rho_max,
        "radial_period": float(sj.analysis.radial_period(model, y0)),
        "apsidal_angle": float(sj.analysis.apsidal_angle(model, y0)),
    }


def main():
    sj.runtime.start()
    rows = {}
    for key in ("1", "2", "3", "4", "5", "6", "7"):
        case = sj.cases.special_case(key)
        rubber = case.model
        marble = sj.RollingSphere(
            rubber.surface, k=rubber.k, g=rubber.g, m=rubber.m, rolling="marble"
        )
        y0 = np.append(np.asarray(case.y0), 0.0)
        traj = sj.simulate(marble, y0, case.t1, num_points=4001, rtol=1e-10, atol=1e-12)
        keep = np.isfinite(np.asarray(traj.t))
        rows[key] = {
            "k": float(rubber.k),
            "rubber": orbit(rubber, case.y0),
            "marble": orbit(marble, y0),
            "marble_integration": {
                "status": sj.Status(int(traj.status)).name,
                "t_end": float(traj.t_end),
                "min_N": float(np.nanmin(np.asarray(traj.normal_force)[keep])),
                "max_abs_spin": float(np.nanmax(np.abs(np.asarray(traj.spin)[keep]))),
                "rho_min": float(np.nanmin(np.asarray(traj.rho)[keep])),
                "rho_max": float(np.nanmax(np.asarray(traj.rho)[keep])),
            },
        }
    print(json.dumps(rows, indent=2))
    print("| case | k | rubber: ρ range, T_r, Δφ | marble: ρ range, T_r, Δφ | marble integrated |")
    print("|---|---|---|---|---|")
    for key, row in rows.items():
        cells = []
        for name in ("rubber", "marble"):
            o = row[name]
            span = f"{o['rho_min']:.6f} – {o['rho_max']:.6f}"
            timing = f"{o['radial_period']:.6f} s, {o['apsidal_angle']:.6f}"
            cells.append(
                f"{o['motion']}, {span}" + ("" if np.isnan(o["radial_period"]) else f", {timing}")
            )
        run = row["marble_integration"]
        cells.append(
            f"{run['status']} at t = {run['t_end']:.4g} s, min N {run['min_N']:.3g}, "
            f"max |s| {run['max_abs_spin']:.3g} m/s"
        )
        print(f"| {key} | {row['k']:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()

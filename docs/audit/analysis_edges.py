"""The orbit analysis at its edges: separatrices at infinity, near-circular orbits, lift-off.

Prints JSON: the separatrices of special case 6's surface from rho0 = 0.5 (rubber and marble)
with their uncertainty and the closed form E = V(inf); the apsidal angle against the radial
amplitude (1e-2 down to 0) on two surfaces, beside the small-oscillation limit; and the
predicted lift-offs beside `simulate`'s LIFTOFF stop.

    python docs/audit/analysis_edges.py
"""

import json

import jax.numpy as jnp
import numpy as np

import spherejax as sj

TIGHT = {"rtol": 1e-13, "atol": 1e-15}


def separatrices():
    six = sj.cases.special_case(6).model
    rows = {}
    for rolling in ("rubber", "marble"):
        model = sj.RollingSphere(six.surface, k=six.k, g=six.g, rolling=rolling)
        fall, escape, error = (float(x) for x in sj.analysis.separatrices(model, 0.5, 0.0))
        rows[rolling] = {"phidot_fall": fall, "phidot_escape": escape, "escape_uncertainty": error}
    depth = -float(six.surface.height(0.5))  # V(inf) = 0: (1 + k) rho0^2 w / 2 = g depth
    rows["rubber"]["closed_form_escape"] = float(np.sqrt(2 * depth / (1.5 * 0.25)))
    return rows


def near_circular():
    surfaces = {"surface 6 at rho = 0.5": (sj.cases.special_case(6).model, 0.5)}
    surfaces["valley (1, 2, 2), k = 0.4, at rho = 2.6"] = (
        sj.RollingSphere(sj.PowerSurface(1.0, 2.0, 2.0), k=0.4, g=1.0),
        2.6,
    )
    rows = {}
    for name, (model, rho) in surfaces.items():
        phidot = float(sj.analysis.circular_phidot(model, rho))
        limit = float(sj.analysis.small_oscillation_apsidal_angle(model, rho))
        table = {"small_oscillation_limit": limit}
        for amplitude in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-8, 0.0):
            y0 = jnp.array([rho, amplitude * rho * phidot, 0.0, phidot])
            angle = float(sj.analysis.apsidal_angle(model, y0))
            table[f"{amplitude:g}"] = {
                "apsidal_angle": angle,
                "relative_to_limit": angle / limit - 1,
            }
        y0 = jnp.array([rho, 1e-2 * rho * phidot, 0.0, phidot])
        table["integration_at_1e-2"] = float(
            sj.analysis.measure_orbit(model, y0, **TIGHT)["apsidal_angle"]
        )
        rows[name] = table
    return rows


def liftoffs():
    five = sj.cases.special_case(5)
    marble = sj.RollingSphere(
        sj.cases.special_case(6).model.surface, k=0.5, g=1.0, rolling="marble"
    )
    cases = {
        "case 5": (five.model, five.y0),
        "case 5 with rhodot0 = -0.5": (five.model, five.y0.at[1].set(-0.5)),
        "marble on surface 6, (0.5, 0, 0, 0.05, 0)": (
            marble,
            jnp.array([0.5, 0.0, 0.0, 0.05, 0.0]),
        ),
    }
    rows = {}
    for name, (model, y0) in cases.items():
        rho, t = (float(x) for x in sj.analysis.liftoff(model, y0))
        traj = sj.simulate(model, y0, 2 * t, num_points=2, **TIGHT)
        rows[name] = {
            "motion": sj.analysis.classify(model, y0).name,
            "predicted_rho": rho,
            "predicted_t": t,
            "simulate_status": sj.Status(int(traj.status)).name,
            "simulate_t": float(traj.t_end),
            "relative_difference_t": float(traj.t_end) / t - 1,
        }
    return rows


def main():
    sj.runtime.start()
    result = {
        "separatrices": separatrices(),
        "near_circular": near_circular(),
        "liftoff": liftoffs(),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

"""Moving surfaces: the turntable, the rotating saddle trap's windows and the spinning bowl.

Prints JSON: the turntable's circle (rate and radius against k omega / (1 + k) and
|v0| (1 + k) / (k omega)) for both rolling models, with the Jacobi integral's drift and the
energy's change; the saddle trap's windows for k = 0, 2/5, 2/3 at |b|/a = 1.5 and 2 in closed
form, each finite edge again by root finding on the Floquet margin, and the most robust rate;
the spinning bowl's two modes against integration.

    python docs/audit/rotating_surfaces.py
"""

import json

import numpy as np

import spherejax as sj

TIGHT = {"rtol": 1e-12, "atol": 1e-13}


def saddle(k, ratio, omega=1.0):
    return sj.RollingBall(sj.Rotating(sj.Paraboloid(1.0, -ratio), omega), k=k)


def turntable():
    k, omega, t1 = 0.4, 1.0, 20.0
    rows = {}
    for rolling, spin in (("rubber", []), ("marble", [0.2])):
        model = sj.RollingBall(sj.Rotating(sj.Paraboloid(0.0, 0.0), omega), k=k, rolling=rolling)
        ts = np.linspace(0.0, t1, 201)
        traj = sj.simulate(model, [1.0, 0.3, 0.0, 0.5, *spin, 0.0], t1, ts=ts, **TIGHT)
        rate, speed = k * omega / (1 + k), np.hypot(0.3, 0.5)
        centre = np.array([1.0 - 0.5 / rate, 0.3 / rate])
        offset = np.stack([traj.x - centre[0], traj.y - centre[1]], -1)
        angle = np.unwrap(np.arctan2(offset[:, 1], offset[:, 0]))
        jacobi = np.asarray(traj.jacobi_integral)
        rows[rolling] = {
            "rate": float(np.polyfit(ts, angle, 1)[0]),
            "rate_expected": rate,
            "radius_error": float(np.max(np.abs(np.linalg.norm(offset, axis=1) - speed / rate))),
            "radius_expected": speed * (1 + k) / (k * omega),
            "jacobi_drift": float(np.ptp(jacobi)),
            "energy_change": float(np.ptp(np.asarray(traj.energy))),
        }
    return rows


def windows():
    rows = {}
    for k in (0.0, 0.4, 2 / 3):
        for ratio in (1.5, 2.0):
            model = saddle(k, ratio)
            closed = sj.analysis.trap_windows(model)
            edges = closed.ravel()[np.isfinite(closed.ravel())]
            floquet = [float(sj.analysis.trap_edge(model, 0.97 * e, 1.03 * e)) for e in edges]
            rows[f"k={k:.4g}, |b|/a={ratio}"] = {
                "windows": [[float(lo), float(hi)] for lo, hi in closed],
                "floquet_edges_minus_closed_form": [
                    f - e for f, e in zip(floquet, edges, strict=True)
                ],
            }
    lower, upper = sj.analysis.trap_windows(saddle(0.4, 2.0))[0]
    rate, robustness = sj.analysis.most_robust_rate(saddle(0.4, 2.0), lower, upper)
    rows["most_robust_rate k=0.4, |b|/a=2"] = [float(rate), float(robustness)]
    return rows


def bowl():
    k, omega, amplitude, t1 = 0.4, 0.8, 1e-4, 30.0
    model = sj.RollingBall(sj.Rotating(sj.Paraboloid(1.0, 1.0), omega), k=k)
    nu = np.roots([1 + k, -k * omega, -1.0])
    ts = np.linspace(0.0, t1, 301)
    traj = sj.simulate(model, [amplitude, 0.0, 0.0, 0.7 * amplitude, 0.0], t1, ts=ts, **TIGHT)
    zeta = np.asarray(traj.x + 1j * traj.y)
    basis = np.exp(1j * np.outer(ts, nu))
    misfit = basis @ np.linalg.lstsq(basis, zeta, rcond=None)[0] - zeta
    return {"nu": nu.tolist(), "relative_misfit": float(np.max(np.abs(misfit)) / amplitude)}


if __name__ == "__main__":
    sj.runtime.start()
    print(json.dumps({"turntable": turntable(), "trap": windows(), "bowl": bowl()}, indent=1))

"""What a ball that rolls, slides, flies and bounces costs: sj.ContactBall against its references.

Prints JSON with, each timed after a compiling run (medians of REPEATS, block_until_ready):
- `landscape`: a sweep of ROWS rows (timed once, after a compiling run of one chunk) over the
  hills of tests/test_contact_reference.py (a hill in a bowl: slips, lift-offs, bounces, grips),
  its rows per second and steps per row, against the independent scipy reference looped over
  REFERENCE_ROWS of the same rows (rows per second, the ratio, and the largest event-time
  difference on those rows);
- `per_mode`: the cost of a step in each mode, from batches whose rows stay in one mode (rolling
  in the bowl under unbounded friction, sliding down a steep incline, flying high above);
- `rolling_vs_rolling_ball`: rows that never leave rolling, as a ContactBall and as the same
  RollingBall, per row (the goal: at most 1.3x).

Environment: SPHEREJAX_CONTACT_ROWS (default 10000), SPHEREJAX_CONTACT_REFERENCE_ROWS (20).
Arguments: the parts to run (default all), e.g. `python benchmarks/contact.py landscape`.
"""

import json
import os
import statistics
import sys
import time

from spherejax import runtime

runtime.start()  # before equinox loads: its run-time checks off, float64, a device per core
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import spherejax as sj  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
from contact_reference import simulate as reference  # noqa: E402
from test_contact_reference import HILLS  # noqa: E402

ROWS = int(os.environ.get("SPHEREJAX_CONTACT_ROWS", 10_000))
REFERENCE_ROWS = int(os.environ.get("SPHEREJAX_CONTACT_REFERENCE_ROWS", 20))
REPEATS = 3
R, K, T1, POINTS = 0.1, 0.4, 5.0, 41
LAWS = dict(mu_static=0.35, mu_kinetic=0.25, restitution=0.5, landing_speed=0.05)


def terrain(x, y, p):
    return p[0] * x + p[1] * (x * x + y * y) / 2 + p[2] * jnp.cos(p[3] * x) * jnp.cos(p[4] * y)


def field(slope=0.0, bowl=0.0, hill=0.0, wx=1.0, wy=1.0):
    return sj.HeightField(terrain, params=jnp.array([slope, bowl, hill, wx, wy]))


HILL_FIELD = field(bowl=0.08, hill=0.25, wx=1.5)


def timed(fn, warm=None, repeats=REPEATS):
    """(median seconds, last result) of `repeats` runs after one compiling run (of `warm`,
    which compiles what fn runs, if given)."""
    jax.block_until_ready((warm or fn)())
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = jax.block_until_ready(fn())
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def hill_starts(rows: int) -> np.ndarray:
    """Rolling starts on the hill's far side, spread over speed and direction."""
    rng = np.random.default_rng(0)
    rolling = np.stack([rng.uniform(-2.6, -2.4, rows), rng.uniform(1.6, 2.4, rows),
                        rng.uniform(0.0, 0.8, rows), rng.uniform(-0.2, 0.2, rows)], 1)  # fmt: skip
    ball = sj.ContactBall(HILL_FIELD, radius=R, k=K, **LAWS)
    return np.asarray(ball.from_rolling(jnp.asarray(rolling)))


def landscape() -> dict:
    model = sj.ContactBall(HILL_FIELD, radius=R, k=K, **LAWS)
    y0s = hill_starts(ROWS)
    chunk = min(ROWS, 1024)
    options = dict(progress=False, num_points=POINTS, chunk_size=chunk)
    seconds, result = timed(lambda: sj.sweep(model, y0s, T1, **options).num_steps,
                            warm=lambda: sj.sweep(model, y0s[:chunk], T1, **options).num_steps,
                            repeats=1)  # fmt: skip
    steps = np.asarray(result)
    some = y0s[:REFERENCE_ROWS]
    start = time.perf_counter()
    runs = [reference(*HILLS, y, T1, radius=R, k=K, mu_s=0.35, mu_k=0.25, e=0.5,
                      landing_speed=0.05, num_points=POINTS) for y in some]  # fmt: skip
    reference_seconds = time.perf_counter() - start
    ours = sj.simulate(model, some, T1, num_points=POINTS).contact_events
    worst = 0.0
    for i, run in enumerate(runs):
        times = np.asarray(ours.t[i])[np.asarray(ours.kind[i]) >= 0]
        if len(times) == len(run.events):
            worst = max([worst, *np.abs(times - [e.t for e in run.events])])
        else:
            worst = float("inf")
    rows_per_second = ROWS / seconds
    reference_rate = REFERENCE_ROWS / reference_seconds
    return {
        "rows": ROWS, "seconds": seconds, "rows_per_second": rows_per_second,
        "steps_per_row": float(np.mean(steps)),
        "reference_rows": REFERENCE_ROWS, "reference_rows_per_second": reference_rate,
        "speedup_over_reference": rows_per_second / reference_rate,
        "largest_event_time_difference": worst,
    }  # fmt: skip


def one_mode_batches() -> dict:
    """model, y0s per mode, each row staying in its mode for the whole span."""
    rows = 256
    spread = np.linspace(0.0, 1.0, rows)
    bowl = sj.ContactBall(field(bowl=0.3, hill=0.05, wx=2.0), radius=R, k=K)
    rolling = bowl.from_rolling(jnp.stack([0.8 + 0.2 * spread, 0.1 + 0 * spread,
                                           -0.3 + 0 * spread, 0.9 + 0 * spread], 1))  # fmt: skip
    theta = 0.9
    incline = sj.ContactBall(field(slope=-np.tan(theta)), radius=R, k=K, mu_static=0.2)
    sliding = np.zeros((rows, 9))
    sliding[:, 2], sliding[:, 4] = R / np.cos(theta), spread
    flying = np.zeros((rows, 9))
    flying[:, 2], flying[:, 3], flying[:, 5] = 1e3, spread, 50.0
    return {"rolling": (bowl, np.asarray(rolling)), "sliding": (incline, sliding),
            "flying": (bowl, flying)}  # fmt: skip


def per_mode() -> dict:
    out = {}
    for mode, (model, y0s) in one_mode_batches().items():
        seconds, traj = timed(lambda m=model, y=y0s: sj.simulate(m, y, 1.0, num_points=POINTS))
        assert set(np.unique(np.asarray(traj.mode))) <= {int(sj.Mode[mode.upper()]), -1}
        steps = int(np.sum(np.asarray(traj.num_steps)))
        out[mode] = {
            "rows": len(y0s),
            "steps": steps,
            "microseconds_per_step": 1e6 * seconds / steps,
        }
    return out


def rolling_vs_rolling_ball() -> dict:
    model, y0s = one_mode_batches()["rolling"]
    rolling = model.rolling_ball
    dim = len(rolling.state_names)
    starts = np.asarray(jax.vmap(lambda y: model.start(y)[1][:dim])(jnp.asarray(y0s)))
    ours, traj = timed(lambda: sj.sweep(model, y0s, 3.0, progress=False, num_points=POINTS)
                       .num_steps)  # fmt: skip
    options = dict(progress=False, num_points=POINTS)
    theirs, their_steps = timed(lambda: sj.sweep(rolling, starts, 3.0, **options).num_steps)
    return {
        "rows": len(y0s), "contact_ball_seconds": ours, "rolling_ball_seconds": theirs,
        "ratio": ours / theirs, "goal": 1.3,
        "steps_per_row": [float(np.mean(traj)), float(np.mean(their_steps))],
    }  # fmt: skip


def main() -> None:
    report = {"device": str(jax.devices()[0])}
    parts = {"per_mode": per_mode, "rolling_vs_rolling_ball": rolling_vs_rolling_ball,
             "landscape": landscape}  # fmt: skip
    for name in sys.argv[1:] or parts:
        part = parts[name]
        start = time.perf_counter()
        report[name] = part()
        print(name, f"{time.perf_counter() - start:.0f} s", json.dumps(report[name]),
              file=sys.stderr, flush=True)  # fmt: skip
    print(json.dumps(report))


if __name__ == "__main__":
    main()

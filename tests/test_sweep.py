"""sweep(): agreement with simulate, batched parameters, the store, resume after kill, sharding."""

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest
import zarr

import spherejax as sj
from spherejax import Status, analysis, cli
from spherejax._sweep import chunks as _chunks
from spherejax._sweep import store as _sweep_store
from spherejax._sweep import sweep as _sweep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SUMMARY_FIELDS = ("status", "t_end", "final", "rho_min", "rho_max", "z_min", "energy_drift")
FIELDS = (*SUMMARY_FIELDS, "num_steps", "y0")

# A small sweep near special case 1 with one invalid row, over y0 and the cone's slope a.
SWEEP_SETUP = """
import numpy as np
import spherejax as sj
case = sj.cases.special_case(1)
rng = np.random.default_rng(7)
y0s = np.asarray(case.y0) * (1 + 0.2 * rng.uniform(-1, 1, (22, 4)))
y0s[5, 0] = -1.0
params = {"surface.a": rng.uniform(0.5, 1.5, 22)}
model, t1 = case.model, 30.0
"""


def _setup():
    scope = {}
    exec(SWEEP_SETUP, scope)
    return scope["model"], scope["y0s"], scope["params"], scope["t1"]


def _assert_same(result, reference, exact=True):
    for name in FIELDS:
        actual, expected = getattr(result, name), getattr(reference, name)
        if exact:
            np.testing.assert_array_equal(actual, expected, err_msg=name)
        else:
            np.testing.assert_allclose(actual, expected, rtol=1e-11, atol=1e-13, err_msg=name)
    for path in reference.params:
        np.testing.assert_array_equal(result.params[path], reference.params[path])


def _run_child(code: str, *args: str, devices: int = 1, prelude: str = "") -> subprocess.Popen:
    """Run the setup and then `code` in a fresh Python with `devices` host devices, sharing the
    suite's compiled functions (JAX's persistent cache)."""
    env = dict(os.environ, XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}")
    header = (
        f"import jax\njax.config.update('jax_enable_x64', True)\n{prelude}\n"
        "from spherejax import runtime\nruntime.use_compilation_cache()\n"
    )
    return subprocess.Popen(
        [sys.executable, "-c", header + SWEEP_SETUP + textwrap.dedent(code), *args],
        env=env,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


@pytest.fixture(scope="module")
def reference():
    model, y0s, params, t1 = _setup()
    return sj.sweep(model, y0s, t1, params=params, chunk_size=4, progress=False)


def test_each_row_matches_its_own_simulate(reference):
    model, y0s, params, t1 = _setup()
    assert reference.status[5] == Status.INVALID_INPUT
    for i in (0, 13, 21):
        row_model = sj.RollingSphere(
            sj.PowerSurface(params["surface.a"][i], 0.0, 1.0), k=model.k, g=model.g
        )
        traj = sj.simulate(row_model, y0s[i], t1, num_points=201)
        assert reference.status[i] == traj.status == Status.SUCCESS
        assert reference.num_steps[i] == traj.num_steps
        np.testing.assert_allclose(reference.final[i], traj.y_end, rtol=1e-12)
        rho = np.asarray(traj.rho)
        np.testing.assert_allclose(reference.rho_min[i], rho.min(), rtol=1e-12)
        np.testing.assert_allclose(reference.rho_max[i], rho.max(), rtol=1e-12)
        # The cone z = a rho: z_min is a rho_min, independently of the library's height.
        np.testing.assert_allclose(reference.z_min[i], params["surface.a"][i] * rho.min())
        energy = np.asarray(traj.energy)
        assert reference.energy_drift[i] < 1e-9
        scale = abs(traj.kinetic_energy[0]) + abs(traj.potential_energy[0])
        expected = np.max(np.abs(energy - energy[0])) / scale
        # A difference of two energies of the order of the scale: rounding is ~1e-14 of it.
        np.testing.assert_allclose(reference.energy_drift[i], expected, rtol=1e-6, atol=1e-13)


def test_refilled_lanes_give_each_row_its_own_simulate_on_a_heterogeneous_map():
    """Rows of special case 6's surface that stay bound, fall in, lift off, escape (a user
    event at rho = 2.5), run out of steps or are invalid, solved 3 lanes per device in rounds:
    each row has simulate's status, steps and end to 1e-12 of its scale."""
    case = sj.cases.special_case(6)
    y0s, _ = sj.sweep_grid(
        [0.3, 0.0, 0.0, 0.05], {"rho": [0.3, 0.9, 1.6], "phidot": [0.05, 0.3, 0.7, 1.2]}
    )
    y0s = np.vstack([y0s, [[-1.0, 0.0, 0.0, 0.1]]])

    def escapes(t, y, model):
        return 2.5 - y[0]

    options = dict(max_steps=128, events=[escapes])
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_chunks, "LANES", 3)
        result = sj.sweep(case.model, y0s, 60.0, progress=False, num_points=51, **options)
    traj = sj.simulate(case.model, y0s, 60.0, num_points=51, **options)
    expected = np.asarray(traj.status)
    assert {int(s) for s in expected} == {
        Status.SUCCESS, Status.LIFTOFF, Status.SINGULAR, Status.MAX_STEPS, Status.EVENT,
        Status.INVALID_INPUT,
    }  # fmt: skip
    np.testing.assert_array_equal(result.status, expected)
    np.testing.assert_array_equal(result.num_steps, np.asarray(traj.num_steps))
    scales = np.stack([np.asarray(case.model.natural_scales(y)) for y in np.abs(y0s)])
    np.testing.assert_allclose(result.final / scales, np.asarray(traj.y_end) / scales, atol=1e-12)
    np.testing.assert_allclose(result.t_end, np.asarray(traj.t_end), rtol=1e-12)
    rho = np.asarray(traj.rho)
    np.testing.assert_allclose(
        result.rho_max, np.nanmax(np.vstack([rho.T, traj.y_end[:, 0]]), 0), rtol=1e-12
    )


def test_drag_makes_the_energy_change_the_energy_dissipated():
    case = sj.cases.special_case(1, friction=True)
    y0s = np.stack([case.y0, np.asarray(case.y0) * 1.1])
    result = sj.sweep(case.model, y0s, 40.0, progress=False)
    for i, y0 in enumerate(y0s):
        traj = sj.simulate(case.model, y0, 40.0)
        lost = float(traj.energy[0] - traj.energy[-1])
        scale = abs(float(traj.kinetic_energy[0])) + abs(float(traj.potential_energy[0]))
        np.testing.assert_allclose(result.energy_drift[i] * scale, lost, rtol=1e-9)


def test_invalid_inputs_are_refused_before_any_solve():
    model, y0s, params, t1 = _setup()
    with pytest.raises(ValueError, match="'surface.q' is not a parameter"):
        sj.sweep(model, y0s, t1, params={"surface.q": params["surface.a"]})
    with pytest.raises(ValueError, match="must have shape \\(22,\\)"):
        sj.sweep(model, y0s, t1, params={"surface.a": params["surface.a"][:3]})
    with pytest.raises(ValueError, match="m=.* must be > 0"):
        sj.sweep(model, y0s, t1, params={"m": -np.ones(22)})
    with pytest.raises(ValueError, match="shape \\(N, 4\\)"):
        sj.sweep(model, y0s[:, :3], t1)


def test_grid_orders_axes_slowest_first():
    y0s, params = sj.sweep_grid((1.0, 0.0, 0.0, 1.0), {"rho": [1, 2], "k": [0.1, 0.2, 0.3]})
    np.testing.assert_array_equal(y0s[:, 0], [1, 1, 1, 2, 2, 2])
    np.testing.assert_array_equal(params["k"], [0.1, 0.2, 0.3] * 2)
    np.testing.assert_array_equal(y0s[:, 3], np.ones(6))


def test_store_round_trip_refusals_and_xarray(tmp_path, reference):
    model, y0s, params, t1 = _setup()
    store = tmp_path / "sweep.zarr"
    stored = sj.sweep(model, y0s, t1, params=params, chunk_size=4, store=store, progress=False)
    _assert_same(stored, reference)
    _assert_same(sj.SweepResult.load(store), reference)
    # Lazily: every field stays a zarr array in the store, read only where it is indexed.
    lazy = sj.SweepResult.load(store, lazy=True)
    assert isinstance(lazy.status, zarr.Array) and isinstance(lazy.rho_min, zarr.Array)
    assert isinstance(lazy.params["surface.a"], zarr.Array) and len(lazy) == len(y0s)
    _assert_same(lazy, reference)
    assert lazy.counts() == reference.counts()
    np.testing.assert_array_equal(lazy.final[3:5], reference.final[3:5])
    with pytest.raises(ValueError, match="give a store"):
        sj.sweep(model, y0s, t1, lazy=True)
    with pytest.raises(ValueError, match="holds a different sweep \\(differing: .*t1"):
        sj.sweep(model, y0s, t1 + 1, params=params, chunk_size=4, store=store)
    other = tmp_path / "notes"
    other.mkdir()
    (other / "keep.txt").write_text("not a store")
    with pytest.raises(ValueError, match="not a sweep store"):
        sj.sweep(model, y0s, t1, store=other)
    assert (other / "keep.txt").exists()
    xr = pytest.importorskip("xarray")
    dataset = xr.open_zarr(store, consolidated=False)
    np.testing.assert_array_equal(dataset["rho_max"].values, reference.rho_max)
    assert dataset["final"].dims == ("trajectory", "state")


def test_resume_after_a_kill_mid_chunk_recomputes_only_what_is_missing(
    tmp_path, reference, monkeypatch
):
    store = tmp_path / "killed.zarr"
    child = _run_child(
        """
        import os, signal, sys
        from spherejax._sweep import store as _sweep_store
        write = _sweep_store.SweepStore.write
        def dying_write(self, index, rows, fields):
            if self.done().sum() == 3:  # half-way through the fourth chunk: no done flag yet
                self.group["status"][rows] = fields["status"]
                os.kill(os.getpid(), signal.SIGKILL)
            write(self, index, rows, fields)
        _sweep_store.SweepStore.write = dying_write
        sj.sweep(model, y0s, t1, params=params, chunk_size=4, store=sys.argv[1])
        """,
        str(store),
    )
    output, _ = child.communicate(timeout=300)
    assert child.returncode == -signal.SIGKILL, output
    with pytest.raises(ValueError, match="unfinished \\(3 of 6 chunks\\)"):
        sj.SweepResult.load(store)
    computed = []
    run_chunk = _sweep.run_chunk
    monkeypatch.setattr(
        _sweep, "run_chunk", lambda *a: computed.append(a[3].start) or run_chunk(*a)
    )
    model, y0s, params, t1 = _setup()
    resumed = sj.sweep(model, y0s, t1, params=params, chunk_size=4, store=store)
    assert computed == [12, 16, 20]
    _assert_same(resumed, reference)


CLUSTER_CONFIG = """
[surface]
a = -0.1
h = 0.08
n = -0.3333333333333333
[sphere]
k = 0.5
[initial]
rho = 0.5
phidot = 0.2
[run]
t1 = 10.0
[sweep]
store = "cluster.zarr"
chunk_size = 2
[sweep.axes]
rho = [0.4, 0.6, 0.8]
phidot = [0.2, 0.6]
"""


def test_a_dask_cluster_gives_the_local_result_also_when_a_worker_dies(tmp_path, reference, capsys):
    """Two worker processes write the store's chunks; then the worker that starts chunk 2 dies
    (a plugin ends its process) and the chunk is run again elsewhere: both results are whole
    and equal to the local one."""
    from distributed import Client, LocalCluster, WorkerPlugin

    model, y0s, params, t1 = _setup()
    marker = tmp_path / "killed"

    class DieOnChunkTwo(WorkerPlugin):
        def transition(self, key, start, finish, **kwargs):
            if finish == "executing" and "chunk-2-" in str(key) and not marker.exists():
                marker.touch()
                os._exit(1)

    options = dict(params=params, chunk_size=4, progress=False)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None)
    with cluster, Client(cluster) as client:
        healthy = sj.sweep(model, y0s, t1, store=tmp_path / "a.zarr", client=client, **options)
        _assert_same(healthy, reference, exact=False)
        client.register_plugin(DieOnChunkTwo())
        survived = sj.sweep(model, y0s, t1, store=tmp_path / "b.zarr", client=client, **options)
        assert marker.exists()
        _assert_same(survived, reference, exact=False)
        with pytest.raises(ValueError, match="needs a store"):
            sj.sweep(model, y0s, t1, client=client, **options)
        # The command: `spherejax sweep CONFIG --scheduler ADDRESS`.
        config = tmp_path / "cluster.toml"
        config.write_text(CLUSTER_CONFIG)
        argv = ["sweep", str(config), "--no-progress", "--scheduler", cluster.scheduler_address]
        assert cli.main(argv) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["rows"] == 6 and sum(report["statuses"].values()) == 6
    assert sj.SweepResult.load(tmp_path / "cluster.zarr").status.shape == (6,)


def test_two_devices_and_two_processes_give_the_single_device_result(tmp_path, reference):
    sharded = _run_child(
        """
        import sys, jax
        assert jax.device_count() == 2
        sj.sweep(model, y0s, t1, params=params, chunk_size=4, store=sys.argv[1])
        """,
        str(tmp_path / "sharded.zarr"),
        devices=2,
    )
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    hosts = [
        _run_child(
            """
            import sys
            assert jax.process_count() == 2 and jax.device_count() == 2
            result = sj.sweep(model, y0s, t1, params=params, chunk_size=4, store=sys.argv[1])
            assert result.counts() == {"SUCCESS": 21, "INVALID_INPUT": 1}, result.counts()
            """,
            str(tmp_path / "hosts.zarr"),
            prelude=f"jax.distributed.initialize('127.0.0.1:{port}', 2, {i})",
        )
        for i in range(2)
    ]
    for child in (sharded, *hosts):
        output, _ = child.communicate(timeout=300)
        assert child.returncode == 0, output
    for name in ("sharded.zarr", "hosts.zarr"):
        _assert_same(sj.SweepResult.load(tmp_path / name), reference, exact=False)


def test_progress_bar_only_on_a_terminal(capsys, monkeypatch):
    model, y0s, _, _ = _setup()
    sj.sweep(model, y0s[:2], 1.0)
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    sj.sweep(model, y0s[:2], 1.0)
    assert "traj/s" in capsys.readouterr().err
    sj.sweep(model, y0s[:2], 1.0, progress=False)
    assert capsys.readouterr().err == ""


def test_a_chunk_solves_no_more_lanes_than_the_sweep_has_rows(monkeypatch):
    """A small sweep costs its own rows, not chunk_size (the padding fills the devices only)."""
    model, y0s, _, _ = _setup()
    lanes, solve = [], _chunks.sweep_chunk
    monkeypatch.setattr(
        _chunks, "sweep_chunk", lambda m, p, y, *rest: lanes.append(len(y)) or solve(m, p, y, *rest)
    )
    devices = jax.local_device_count()
    sj.sweep(model, y0s[:2], 1.0, progress=False)  # the default chunk_size is 1024
    sj.sweep(model, y0s[:3], 1.0, chunk_size=2, progress=False)
    assert lanes == [-(-2 // devices) * devices] * 3


def test_phase_diagram_matches_the_analytic_separatrix():
    """Surface 6 (case 6) from rho0 = 0.5 at rest radially: falls, bound, escapes."""
    case = sj.cases.special_case(6)
    fall, escape = (float(x) for x in analysis.critical_phidot(case.model, 0.5, 0.0))
    phidots = np.array([0.6, 0.9, 1.1, 1.5, 2.0, 3.0, 4.0]) * fall
    y0s, _ = sj.sweep_grid(case.y0, {"phidot": phidots})
    result = sj.sweep(case.model, y0s, 150.0, num_points=3001, progress=False)
    for i, phidot in enumerate(phidots):
        if phidot < fall:
            assert result.status[i] == Status.SINGULAR
        elif phidot < escape:
            assert result.status[i] == Status.SUCCESS
            rho_min, rho_max = (float(x) for x in analysis.turning_points(case.model, y0s[i]))
            assert rho_min - 1e-9 <= result.rho_min[i] <= rho_min * (1 + 1e-3)
            assert rho_max * (1 - 1e-3) <= result.rho_max[i] <= rho_max + 1e-9
        else:
            assert np.isinf(analysis.turning_points(case.model, y0s[i])[1])
            assert result.status[i] == Status.SUCCESS
            assert result.final[i, 0] > 20 and result.final[i, 1] > 0


def test_trajectories_on_request_in_memory_and_in_the_store(tmp_path):
    case = sj.cases.special_case(1)
    y0s = np.stack([case.y0, np.asarray(case.y0) * 1.1])
    traj = sj.simulate(case.model, y0s, 5.0, num_points=21)
    in_memory = sj.sweep(case.model, y0s, 5.0, num_points=21, trajectories=True, progress=False)
    store = tmp_path / "with_samples.zarr"
    sj.sweep(case.model, y0s, 5.0, num_points=21, trajectories=True, store=store)
    for result in (in_memory, sj.SweepResult.load(store)):
        np.testing.assert_allclose(result.ys, traj.ys, rtol=1e-12)
        np.testing.assert_allclose(result.t, traj.t)
    assert sj.sweep(case.model, y0s, 5.0, num_points=21, progress=False).ys is None


def test_a_store_never_resumes_another_functions_sweep(tmp_path):
    """Two FunctionSurfaces with equal params but different functions used to share a
    fingerprint (function addresses were stripped), so resume=True reused the other's chunks."""
    y0s = np.array([[1.0, 0.0, 0.0, 0.5]])
    bowl = sj.RollingSphere(sj.FunctionSurface(lambda rho, p: p * rho**2, 0.5))
    cone = sj.RollingSphere(sj.FunctionSurface(lambda rho, p: p * rho, 0.5))
    store = tmp_path / "store"
    sj.sweep(bowl, y0s, 1.0, store=store, progress=False)
    with pytest.raises(_sweep_store.StoreMismatchError, match="different sweep"):
        sj.sweep(cone, y0s, 1.0, store=store, progress=False)
    # A closure's captured value is part of what the function computes.
    scale = 2.0
    scaled = sj.RollingSphere(sj.FunctionSurface(lambda rho, p: scale * p * rho**2, 0.5))
    with pytest.raises(_sweep_store.StoreMismatchError):
        sj.sweep(scaled, y0s, 1.0, store=store, progress=False)
    # The same function resumes.
    again = sj.RollingSphere(sj.FunctionSurface(lambda rho, p: p * rho**2, 0.5))
    assert sj.sweep(again, y0s, 1.0, store=store, progress=False).status[0] == 0


def test_a_callable_that_cannot_be_fingerprinted_refuses_to_resume(tmp_path):
    class Profile:
        def __call__(self, rho, p):
            return p * rho**2

    model = sj.RollingSphere(sj.FunctionSurface(Profile(), 0.5))
    y0s = np.array([[1.0, 0.0, 0.0, 0.5]])
    # A new store runs, marked not resumable; reopening it to resume names the value.
    first = sj.sweep(model, y0s, 1.0, store=tmp_path / "s", progress=False)
    assert first.status[0] == 0
    with pytest.raises(ValueError, match="cannot resume.*Profile.*resume=False"):
        sj.sweep(model, y0s, 1.0, store=tmp_path / "s", progress=False)
    result = sj.sweep(model, y0s, 1.0, store=tmp_path / "s", resume=False, progress=False)
    assert result.status[0] == 0


def test_a_store_of_an_older_format_is_refused_with_a_message(tmp_path):
    import zarr

    model = sj.RollingSphere(sj.PowerSurface(0.5, 0.0, 2.0))
    store = tmp_path / "old"
    sj.sweep(model, np.array([[1.0, 0.0, 0.0, 0.5]]), 1.0, store=store, progress=False)
    group = zarr.open_group(store, mode="r+")
    manifest = dict(group.attrs["spherejax_sweep"])
    del manifest["summaries"]
    group.attrs["spherejax_sweep"] = manifest | {"format": 3}
    with pytest.raises(ValueError, match="older spherejax \\(store format 3\\)"):
        sj.SweepResult.load(store)

"""Traces kept across processes (`spherejax._trace_cache`): a later process loads a solve's trace
instead of tracing it, and gets the same bits; a trace is named only by what fixes it, a user's
function by what it computes."""

import hashlib
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.sharding import Mesh

import spherejax as sj
from spherejax._caching import trace_cache as _trace_cache
from spherejax._caching.fingerprint import described
from spherejax._solve import batch as _solve


def named_description(value):
    return described(value)[0]


# Prints a solve's end and a two-device sweep's to the last bit, and the functions it exported
# (traced and kept): with the traces kept in argv[1], or (argv[2] == "off") with the compiled
# functions kept only.
SCRIPT = """
import sys
import jax
jax.config.update("jax_enable_x64", True)
import spherejax as sj
from spherejax._caching import trace_cache as _trace_cache
exported = []
export = _trace_cache._export
_trace_cache._export = lambda *args: exported.append(args) or export(*args)
sj.runtime.use_compilation_cache()  # the suite's, so that only the tracing is new
_trace_cache.use_directory(None if sys.argv[2] == "off" else sys.argv[1])
case = sj.cases.special_case(6)
traj = sj.simulate(case.model, case.y0, 20.0, num_points=11)
print(traj.message.split(":")[0], float(traj.t_end).hex(), [float(v).hex() for v in traj.ys[-1]])
y0s = [case.y0, (0.6, 0.0, 0.0, 0.3)]  # a sweep's rows, split over the two devices
print([float(v).hex() for v in sj.sweep(case.model, y0s, 5.0, progress=False).final.ravel()])
print(sorted(args[0].__name__ for args in exported))
"""


def test_a_later_process_loads_the_solve_and_gets_the_same_bits(tmp_path):
    def run(traces: str) -> list[str]:
        argv = [sys.executable, "-c", SCRIPT, str(tmp_path), traces]
        env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
        out = subprocess.run(argv, capture_output=True, text=True, timeout=300, env=env)
        assert out.returncode == 0, out.stderr[-3000:]
        return out.stdout.splitlines()

    first, second, untraced = run("on"), run("on"), run("off")
    assert first[0].startswith("SINGULAR at t = 13.4997")
    assert first[2] == "['initial_statuses', 'solve_batch', 'sweep_chunk']"
    assert second[2] == untraced[2] == "[]"
    assert first[:2] == second[:2] == untraced[:2]
    assert len(list(tmp_path.glob("*.jaxexport"))) == 3


def _key(fn, *args):
    leaves, treedef = jax.tree.flatten(args)
    try:
        return _trace_cache._key(fn, leaves, treedef)[0]
    except _trace_cache._Unnamed:
        return None


def test_a_trace_is_named_by_structure_shapes_and_static_values():
    case = sj.cases.special_case(6)
    batch = jnp.asarray([case.y0])
    key = _key(_solve.initial_statuses, case.model, {}, batch)
    assert key is not None
    # Other parameter values share the trace; another static value or shape does not.
    other = sj.RollingSphere(sj.PowerSurface(a=2.0, h=0.5, n=-1.0), k=0.2, g=3.0)
    assert _key(_solve.initial_statuses, other, {}, batch) == key
    marble = sj.RollingSphere(case.model.surface, k=0.4, g=1.0, rolling="marble")
    assert _key(_solve.initial_statuses, marble, {}, batch) != key
    assert _key(_solve.initial_statuses, case.model, {}, jnp.stack([batch[0]] * 2)) != key
    assert _key(_solve.initial_statuses, case.model, {}, batch.astype(jnp.float32)) != key
    # A tracer keeps to filter_jit.
    jax.jit(lambda y: assert_unnamed(_key(_solve.initial_statuses, case.model, {}, y)))(batch)


def test_a_users_function_is_named_by_what_it_computes():
    def key(fn) -> str | None:
        model = sj.RollingSphere(sj.FunctionSurface(fn, jnp.ones(1)), k=0.4)
        return _key(_solve.initial_statuses, model, {}, jnp.ones((1, 4)))

    # Two processes (here two namespaces) that define the same function share its trace.
    source = "def well(rho, p):\n    return -p[0] / rho"
    first, second = {}, {}
    exec(source, first)
    exec(source, second)
    assert key(first["well"]) is not None and key(first["well"]) == key(second["well"])
    assert key(lambda rho, p: -p[0] / rho) != key(first["well"])  # another name
    assert key(lambda rho, p: -2 * p[0] / rho) != key(lambda rho, p: -3 * p[0] / rho)

    def scaled(depth):  # what a closure captures, and a default, are values it computes with
        return lambda rho, p: -depth * p[0] / rho

    assert key(scaled(2.0)) == key(scaled(2.0)) != key(scaled(3.0))
    assert key(lambda rho, p, c=2.0: -c * p[0] / rho) != key(lambda rho, p, c=3.0: -c * p[0] / rho)
    # The globals read by a function nested in it count too: editing `helper` renames it.
    namespace = {}
    exec(
        "def helper(r):\n    return r**2\ndef fn(rho, p):\n    return (lambda r: helper(r))(rho)",
        namespace,
    )
    before = key(namespace["fn"])
    exec("def helper(r):\n    return r**3", namespace)
    assert key(namespace["fn"]) != before
    # Nothing pins down a module outside the libraries, or an object of a user's class.
    assert key(lambda rho, p: rho * len(os.sep)) is None

    class Profile:
        def __call__(self, rho, p):
            return p[0] * rho**2

    assert key(Profile()) is None


def assert_unnamed(key):
    assert key is None


def test_an_unreadable_trace_is_exported_again_and_a_refused_one_is_traced_as_usual(
    tmp_path, monkeypatch
):
    monkeypatch.setattr(_trace_cache, "directory", tmp_path)
    monkeypatch.setattr(_trace_cache, "_loaded", {})
    case = sj.cases.special_case(6)
    batch = jnp.asarray([case.y0])
    expected = jax.tree.map(np.asarray, _solve.initial_statuses(case.model, {}, batch))
    (kept,) = tmp_path.glob("*.jaxexport")
    os.utime(kept, (1e9, 1e9))
    _trace_cache._loaded.clear()
    jax.tree.map(
        np.testing.assert_array_equal, _solve.initial_statuses(case.model, {}, batch), expected
    )
    assert kept.stat().st_mtime > 1e9 + 1  # loading it marks it used, the last to be pruned
    kept.write_bytes(b"cut short")
    _trace_cache._loaded.clear()
    again = _solve.initial_statuses(case.model, {}, batch)
    jax.tree.map(np.testing.assert_array_equal, again, expected)
    assert kept.stat().st_size > 1000
    # A trace jax.export cannot write (one holding a host callback) is marked, and traced.
    _trace_cache._loaded.clear()
    kept.unlink()

    def cannot_export(*args):
        raise ValueError("Cannot serialize code with custom calls")

    monkeypatch.setattr(_trace_cache, "_export", cannot_export)
    traced = _solve.initial_statuses(case.model, {}, batch)
    jax.tree.map(np.testing.assert_array_equal, traced, expected)
    assert list(tmp_path.glob("*.refused")) and not list(tmp_path.glob("*.jaxexport"))


def test_past_their_size_the_least_recently_used_traces_are_deleted(tmp_path):
    for age, name in enumerate(["new", "used", "old"]):
        path = tmp_path / f"{name}.jaxexport"
        path.write_bytes(b"x" * 100)
        os.utime(path, (1e9 - 100 * age, 1e9 - 100 * age))
    (tmp_path / "other.refused").write_bytes(b"")
    _trace_cache._prune(tmp_path, kept_bytes=250)
    assert sorted(path.name for path in tmp_path.iterdir()) == [
        "new.jaxexport", "other.refused", "used.jaxexport"
    ]  # fmt: skip


def _closure_over_an_empty_cell():
    def uses(x):
        return later(x)

    return uses
    later = abs  # never run: the cell `uses` reads stays empty


class _Unprintable:
    def __repr__(self):
        raise RuntimeError("no text")


@pytest.mark.parametrize(
    ("value", "named"),
    [((1, 1.0, True, "x", None), True), (jnp.sin, True), (np.float64, True),
     (lambda x: x, True), (lambda: os.getcwd(), False), (print, True), (sj.PowerSurface, True),
     (object(), False), (_closure_over_an_empty_cell(), False), ((1, _Unprintable()), False),
     (sj.PowerSurface(a=1.0, h=0.0, n=2.0), True)],
)  # fmt: skip
def test_static_values_are_named_only_when_what_they_compute_is_pinned_down(value, named):

    assert (named_description(value) is not None) == named


def test_a_mesh_is_named_by_its_devices_and_axes():

    devices = np.array(jax.devices()[:1])
    batch, other = Mesh(devices, ("batch",)), Mesh(devices, ("rows",))
    assert named_description(batch) == named_description(Mesh(devices, ("batch",)))
    assert named_description(batch) != named_description(other)
    assert f"{devices[0].platform}:{devices[0].id}" in named_description(batch)


def test_a_static_module_is_named_by_its_arrays_values_not_by_what_it_prints():

    one, two = sj.PowerSurface(a=1.0, h=0.0, n=2.0), sj.PowerSurface(a=2.0, h=0.0, n=2.0)
    assert repr(one) == repr(two)  # equinox prints f64[] for each
    assert named_description(one) != named_description(two)
    assert named_description(one) == named_description(sj.PowerSurface(a=1.0, h=0.0, n=2.0))


def test_editing_a_source_file_in_a_subfolder_names_every_trace_anew(tmp_path, monkeypatch):
    import shutil

    package = tmp_path / "spherejax"
    shutil.copytree(os.path.dirname(sj.__file__), package)
    case = sj.cases.special_case(6)
    args = (case.model, {}, jnp.asarray([case.y0]))
    monkeypatch.setattr(_trace_cache, "_fingerprint", lambda: _trace_cache.source_digest(package))
    before = _key(_solve.initial_statuses, *args)
    edited = package / "_solve" / "kernel.py"
    edited.write_text(edited.read_text() + "\n# an edit\n")
    assert _key(_solve.initial_statuses, *args) != before  # the old trace is not used


def _kept_initial_statuses(tmp_path, monkeypatch):
    monkeypatch.setattr(_trace_cache, "directory", tmp_path)
    monkeypatch.setattr(_trace_cache, "_loaded", {})
    monkeypatch.setattr(_trace_cache, "_refused", set())
    case = sj.cases.special_case(6)
    batch = jnp.asarray([case.y0])
    expected = jax.tree.map(np.asarray, _solve.initial_statuses(case.model, {}, batch))
    return case.model, batch, expected


def _assert_checksummed(path):
    data = path.read_bytes()
    head = len(_trace_cache._MAGIC)
    assert hashlib.sha256(data[head + 32 :]).digest() == data[head : head + 32]


def test_a_kept_trace_with_flipped_bytes_is_deleted_and_exported_again(tmp_path, monkeypatch):
    model, batch, expected = _kept_initial_statuses(tmp_path, monkeypatch)
    (kept,) = tmp_path.glob("*.jaxexport")
    _assert_checksummed(kept)
    original = kept.read_bytes()
    for where in (len(original) // 2, len(original) - 1, len(_trace_cache._MAGIC)):
        data = bytearray(original)
        data[where] ^= 0x55  # the middle of the module, its end, the checksum itself
        kept.write_bytes(bytes(data))
        _trace_cache._loaded.clear()
        again = _solve.initial_statuses(model, {}, batch)
        jax.tree.map(np.testing.assert_array_equal, again, expected)
        _assert_checksummed(kept)


def test_a_kept_trace_that_fails_when_first_run_is_exported_again(tmp_path, monkeypatch):
    model, one, _ = _kept_initial_statuses(tmp_path, monkeypatch)
    (kept,) = tmp_path.glob("*.jaxexport")
    two = jnp.stack([one[0], one[0] * 1.1])
    key = _key(_solve.initial_statuses, model, {}, two)
    wrong = tmp_path / f"{key}.jaxexport"
    wrong.write_bytes(kept.read_bytes())  # a sound trace of another shape: fails when run
    _trace_cache._loaded.clear()
    got = _solve.initial_statuses(model, {}, two)
    _trace_cache.use_directory(None)
    try:
        expected = _solve.initial_statuses(model, {}, two)
    finally:
        _trace_cache.use_directory(tmp_path)
    jax.tree.map(np.testing.assert_array_equal, got, expected)
    assert wrong.read_bytes() != kept.read_bytes()
    _assert_checksummed(wrong)


def test_a_call_that_cannot_be_kept_says_why_once_at_debug_level(tmp_path, monkeypatch, caplog):
    class Profile:
        def __call__(self, rho, p):
            return p[0] * rho**2

    monkeypatch.setattr(_trace_cache, "directory", tmp_path)
    model = sj.RollingSphere(sj.FunctionSurface(Profile(), jnp.ones(1)), k=0.4)
    with caplog.at_level("DEBUG", logger=_trace_cache.__name__):
        for _ in range(2):
            _solve.initial_statuses(model, {}, jnp.ones((1, 4)))
    said = [r.getMessage() for r in caplog.records if "traced as usual" in r.getMessage()]
    assert len(said) == 1 and "Profile" in said[0], said
    assert not list(tmp_path.iterdir())


def test_jaxs_cache_is_bounded_and_its_unbounded_entries_get_their_last_use(tmp_path):
    from spherejax._caching import process

    assert jax.config.jax_compilation_cache_max_size == process.MAX_CACHE_BYTES == 2 * 2**30
    entry = tmp_path / "jit_f-0123-cache"
    entry.write_bytes(b"compiled")
    process._date_unbounded_entries(tmp_path)
    used = tmp_path / "jit_f-0123-atime"
    assert int.from_bytes(used.read_bytes(), "little") == entry.stat().st_mtime_ns

import gc
import logging
import os

os.environ.setdefault("MPLBACKEND", "Agg")

from spherejax import runtime  # noqa: E402 (imports neither JAX nor equinox)

# Before equinox is imported, as the command does: its run-time checks are host callbacks, which
# JAX's persistent cache never keeps (and the subprocesses inherit the setting).
runtime.skip_equinox_checks()

import jax  # noqa: E402
import pytest  # noqa: E402

jax.config.update("jax_enable_x64", True)
# Compiled functions are shared between the two workers, the notebooks' kernels, the
# subprocesses and later runs through JAX's persistent cache (see spherejax.runtime).
runtime.use_compilation_cache()
# The line a first call says before it compiles depends on how warm the caches are; the command's
# in-process tests (whose `runtime.start()` shows it) check their stderr line by line.
logging.getLogger("spherejax.compiling").setLevel(logging.WARNING)


FIRST = ("contact gradients", "test_notebooks")
"""The work that takes longest from empty caches, which the workers start with (the rest follows
in collection order): the ContactBall gradients and fit, and the notebooks."""


def pytest_collection_modifyitems(items):
    """One worker runs each module (its own `xdist_group` unless it names one), so that the
    programs its tests share are compiled once, not by both workers at the same time; each
    notebook is a unit of its own (it runs in its own kernel). FIRST's units come first."""
    for item in items:
        module = item.path.stem
        if module != "test_notebooks" and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(module))

    def rank(item):
        marker = item.get_closest_marker("xdist_group")
        unit = marker.args[0] if marker else item.path.stem
        return FIRST.index(unit) if unit in FIRST else len(FIRST)

    items.sort(key=rank)


RELEASE_ABOVE = 3 * 2**30
"""A worker frees its compiled functions when a module ends with more memory than this."""


def _resident_bytes() -> int:
    try:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:  # not Linux: free them after every module
        return RELEASE_ABOVE + 1


def _release_if_large() -> None:
    """Free the compiled functions (and the cycles that hold them) above RELEASE_ABOVE."""
    if _resident_bytes() > RELEASE_ABOVE:
        jax.clear_caches()
        gc.collect()


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_functions():
    """Free the compiled functions when a module ends holding more than RELEASE_ABOVE: a worker
    keeps the memory of every solve it compiled otherwise (7 GB by the end of the suite).
    Until then, later modules reuse the traces and compilations of earlier ones; after it,
    they load what they share from the persistent cache."""
    yield
    _release_if_large()


@pytest.fixture
def room_to_compile():
    """Free the compiled functions before a test that compiles a program of several GB (a
    ContactBall's gradient or fit), where the worker already holds more than RELEASE_ABOVE: its
    peak is then its own, not its own on top of its module's (a CI worker died in the fit)."""
    _release_if_large()


@pytest.fixture
def host_callbacks(monkeypatch):
    """The host callbacks traced from here on (JAX's persistent cache keeps no compiled function
    that holds one): a list that grows with each. In-memory caches are cleared first, so that
    what the test runs is traced afresh; the probe is checked to see a host callback such as
    equinox's run-time checks (which the suite turns off, as the command does) would make."""
    traced = []
    pure_callback = jax.pure_callback
    monkeypatch.setattr(
        jax, "pure_callback", lambda *a, **k: traced.append(a) or pure_callback(*a, **k)
    )
    jax.jit(lambda x: jax.pure_callback(abs, jax.ShapeDtypeStruct((), x.dtype), x))(1.0)
    assert traced, "the probe does not see equinox's checks"
    traced.clear()
    jax.clear_caches()
    return traced

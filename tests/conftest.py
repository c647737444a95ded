import os

os.environ.setdefault("MPLBACKEND", "Agg")

import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import pytest  # noqa: E402

from spherejax import runtime  # noqa: E402

jax.config.update("jax_enable_x64", True)
# Compiled functions are shared between the two workers, the notebooks' kernels, the
# subprocesses and later runs through JAX's persistent cache (see spherejax.runtime).
runtime.use_compilation_cache()


RELEASE_ABOVE = 3 * 2**30
"""A worker frees its compiled functions when a module ends with more memory than this."""


def _resident_bytes() -> int:
    try:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:  # not Linux: free them after every module
        return RELEASE_ABOVE + 1


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_functions():
    """Free the compiled functions when a module ends holding more than RELEASE_ABOVE: a worker
    keeps the memory of every solve it compiled otherwise (7 GB by the end of the suite).
    Until then, later modules reuse the traces and compilations of earlier ones; after it,
    they load what they share from the persistent cache."""
    yield
    if _resident_bytes() > RELEASE_ABOVE:
        jax.clear_caches()


@pytest.fixture
def host_callbacks(monkeypatch):
    """The host callbacks traced from here on (JAX's persistent cache keeps no compiled function
    that holds one): a list that grows with each. In-memory caches are cleared first, so that
    what the test runs is traced afresh; the probe is checked to see equinox's run-time checks."""
    traced = []
    pure_callback = jax.pure_callback
    monkeypatch.setattr(
        jax, "pure_callback", lambda *a, **k: traced.append(a) or pure_callback(*a, **k)
    )
    jax.jit(lambda x: eqx.error_if(x, x < 0, "negative"))(1.0)
    assert traced, "the probe does not see equinox's checks"
    traced.clear()
    jax.clear_caches()
    return traced

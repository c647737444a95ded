import os

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402
import pytest  # noqa: E402

from spherejax import runtime  # noqa: E402

jax.config.update("jax_enable_x64", True)
# Compiled functions are shared between the two workers, the notebooks' kernels, the
# subprocesses and later runs through JAX's persistent cache (see spherejax.runtime).
runtime.use_compilation_cache()


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_functions():
    """Free each module's compiled functions when it ends: a worker keeps the memory of every
    solve it compiled otherwise (7 GB by the end of the suite). Later modules load what they
    share from the persistent cache."""
    yield
    jax.clear_caches()

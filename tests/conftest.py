import os

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402

from spherejax import runtime  # noqa: E402

jax.config.update("jax_enable_x64", True)
# Compiled functions are shared between the two workers, the notebooks' kernels, the
# subprocesses and later runs through JAX's persistent cache (see spherejax.runtime).
runtime.use_compilation_cache()

"""Process set-up for programs that own their process: the command, notebooks, scripts, tests.

The implementation lives in `spherejax._caching.process`; this module re-exports it."""

from ._caching.process import CACHE_ENV as CACHE_ENV
from ._caching.process import CHECKS_ENV as CHECKS_ENV
from ._caching.process import default_cache_dir as default_cache_dir
from ._caching.process import skip_equinox_checks as skip_equinox_checks
from ._caching.process import start as start
from ._caching.process import use_compilation_cache as use_compilation_cache
from ._caching.process import use_every_core as use_every_core

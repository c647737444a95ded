"""The `spherejax` command. It owns its process: float64, one XLA device per core, and JAX's
persistent compilation cache (`spherejax.runtime.start`).

The implementation lives in `spherejax._command.main`; this module re-exports it."""

from ._command.main import EPILOG as EPILOG
from ._command.main import PACKAGE as PACKAGE
from ._command.main import build_parser as build_parser
from ._command.main import main as main

if __name__ == "__main__":
    main()

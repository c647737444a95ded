"""Tracing without host callbacks, so that JAX's persistent compilation cache keeps the result.

JAX writes no compiled function that holds a host callback to its persistent cache, and the
run-time checks of equinox (`error_if`, behind diffrax's input checks and lineax's `throw`) are
host callbacks: a solve or a fit step holding one is compiled again, for 20-30 s, in every
process. The library makes these checks itself, or reports their failure as a status, so it
traces diffrax and optimistix without them.
"""

import contextlib
import functools
from collections.abc import Callable

import diffrax._integrate
import optimistix._ad

# The modules as imported: each context restores these, so that two threads tracing at once
# never leave a stand-in in place.
_EQXI = diffrax._integrate.eqxi
_LX = optimistix._ad.lx


class _WithoutInputChecks:
    """`equinox.internal` as diffrax's integrator sees it, except that `error_if` passes its
    argument through."""

    def __init__(self, module):
        self._module = module

    def __getattr__(self, name):
        return getattr(self._module, name)

    @staticmethod
    def error_if(x, pred, msg):
        return x


class _SolvesWithoutThrow:
    """`lineax` as optimistix's implicit derivatives see it, except that `linear_solve` reports
    a failure in its result (a non-finite tangent) rather than raising."""

    def __init__(self, module):
        self._module = module

    def __getattr__(self, name):
        return getattr(self._module, name)

    def linear_solve(self, *args, **kwargs):
        return self._module.linear_solve(*args, **{**kwargs, "throw": False})


@contextlib.contextmanager
def diffrax_input_checks_skipped():
    """Trace diffeqsolve without its run-time checks of its inputs (saveat.ts sorted and within
    [t0, t1]; dt0's sign), which the caller makes before it solves."""
    diffrax._integrate.eqxi = _WithoutInputChecks(_EQXI)
    try:
        yield
    finally:
        diffrax._integrate.eqxi = _EQXI


@contextlib.contextmanager
def implicit_derivatives_without_throw():
    """Trace optimistix's implicit derivatives (of a root find, of an event time) with a linear
    solve that does not raise: a failure (a grazing root) gives a non-finite tangent, which the
    fits report and a user sees, instead of an exception."""
    optimistix._ad.lx = _SolvesWithoutThrow(_LX)
    try:
        yield
    finally:
        optimistix._ad.lx = _LX


def cacheable(compiled: Callable) -> Callable:
    """`compiled` (a jitted function, such as a fit's step) traced with
    `implicit_derivatives_without_throw`."""

    @functools.wraps(compiled)
    def traced_without_throw(*args, **kwargs):
        with implicit_derivatives_without_throw():
            return compiled(*args, **kwargs)

    return traced_without_throw

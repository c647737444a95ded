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


class _StandIn:
    """A module as one library sees it, with some of its functions replaced."""

    def __init__(self, module, **replacements):
        self._module = module
        self.__dict__.update(replacements)

    def __getattr__(self, name):
        return getattr(self._module, name)


# The modules as imported: each context restores these, so that two threads tracing at once
# never leave a stand-in in place.
_EQXI = diffrax._integrate.eqxi
_LX = optimistix._ad.lx
_EQXI_UNCHECKED = _StandIn(_EQXI, error_if=lambda x, pred, msg: x)
_LX_NO_THROW = _StandIn(
    _LX, linear_solve=lambda *args, **kwargs: _LX.linear_solve(*args, **{**kwargs, "throw": False})
)


@contextlib.contextmanager
def _standing_in(owner, name: str, original, stand_in):
    setattr(owner, name, stand_in)
    try:
        yield
    finally:
        setattr(owner, name, original)


def diffrax_input_checks_skipped():
    """Trace diffeqsolve without its run-time checks of its inputs (saveat.ts sorted and within
    [t0, t1]; dt0's sign), which the caller makes before it solves: diffrax's integrator sees
    an `equinox.internal` whose `error_if` passes its argument through."""
    return _standing_in(diffrax._integrate, "eqxi", _EQXI, _EQXI_UNCHECKED)


def implicit_derivatives_without_throw():
    """Trace optimistix's implicit derivatives (of a root find, of an event time) with a linear
    solve that does not raise: a failure (a grazing root) gives a non-finite tangent, which the
    fits report and a user sees, instead of an exception."""
    return _standing_in(optimistix._ad, "lx", _LX, _LX_NO_THROW)


def cacheable(compiled: Callable) -> Callable:
    """`compiled` (a jitted function, such as a fit's step) traced with
    `implicit_derivatives_without_throw`."""

    @functools.wraps(compiled)
    def traced_without_throw(*args, **kwargs):
        with implicit_derivatives_without_throw():
            return compiled(*args, **kwargs)

    return traced_without_throw

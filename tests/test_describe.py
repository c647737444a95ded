"""The one describer behind kept traces and sweep stores (`spherejax._caching.fingerprint`):
every value is described exactly or refused, and a refused value keeps a call's trace from being
kept and a sweep's store from being resumed, alike."""

import collections
import os
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.sparse
from scipy.spatial.transform import Rotation

import spherejax as sj
from spherejax._caching import trace_cache
from spherejax._caching.fingerprint import UndescribableError, describe, described, fingerprint
from spherejax._solve import batch as kernel

Params = collections.namedtuple("Params", "depth")


class _Holder:
    def f(self, rho, p):
        return p[0] * rho**2


@jax.jit
def _jitted_helper(rho):
    return rho**2


MASKED = np.ma.masked_array([1.0, 2.0, 3.0], mask=[False, True, False])
SPARSE = scipy.sparse.csr_array(np.eye(3))
TURN = Rotation.from_rotvec([0.0, 0.0, 0.3])
OBJECTS = np.array([1.0, "a"], dtype=object)
PARAMS = Params(2.0)
HOLDER = _Holder()
USER = types.ModuleType("user_settings")
USER.scale = 2.0


def _reads_a_file(rho, p):
    with open(os.devnull) as stream:
        return p[0] * rho**2 + len(stream.read())


# Each refused value, with the word its message names it by.
REFUSED = {
    "a library object (scipy.sparse)": (lambda rho, p: p[0] * rho**2 * SPARSE.sum(), "SPARSE"),
    "a library object (Rotation)": (lambda rho, p: p[0] * rho**2 * TURN.magnitude(), "TURN"),
    "an impure function": (_reads_a_file, "open"),
    "numpy's file reader": (
        lambda rho, p: p[0] * rho**2 + np.fromfile(os.devnull).size,
        "numpy.fromfile",
    ),
    "an object-dtype array": (lambda rho, p: p[0] * rho**2 * OBJECTS.size, "OBJECTS"),
    "a user's module": (lambda rho, p: p[0] * rho**2 * USER.scale, "user_settings"),
    "a user's object's method": (HOLDER.f, "_Holder.f"),
    "a user's NamedTuple": (lambda rho, p: PARAMS.depth * p[0] * rho**2, "PARAMS"),
    "a jax.jit helper": (lambda rho, p: p[0] * _jitted_helper(rho), "_jitted_helper"),
}


def _model(fn):
    return sj.RollingSphere(sj.FunctionSurface(fn, jnp.ones(1)), k=0.4)


def _trace_key(fn):
    leaves, treedef = jax.tree.flatten((_model(fn), {}, jnp.ones((1, 4))))
    try:
        return trace_cache._key(kernel.initial_statuses, leaves, treedef)[0]
    except trace_cache._Unnamed:
        return None


def _sweep_fingerprint(fn):
    return fingerprint(_model(fn), np.ones((1, 4)), {}, {"t1": 1.0})


@pytest.mark.parametrize("case", sorted(REFUSED))
def test_a_refused_value_is_neither_kept_nor_resumable_and_is_named(case):
    fn, word = REFUSED[case]
    text, reason = described(fn)
    assert text is None and word in reason
    assert _trace_key(fn) is None
    manifest = _sweep_fingerprint(fn)
    assert word in manifest["not_resumable"]
    assert _sweep_fingerprint(fn)["inputs_sha256"] != manifest["inputs_sha256"]


def test_a_value_on_a_library_module_is_described_by_its_value():
    np.user_scale = 2.0
    try:

        def fn(rho, p):
            return p[0] * rho**2 * np.user_scale

        before, key, manifest = describe(fn), _trace_key(fn), _sweep_fingerprint(fn)
        np.user_scale = 3.0
        assert describe(fn) != before and _trace_key(fn) != key
        assert _sweep_fingerprint(fn) != manifest and "not_resumable" not in manifest
        np.user_scale = 2.0
        assert describe(fn) == before and _trace_key(fn) == key == _trace_key(fn)
        assert _sweep_fingerprint(fn) == manifest
    finally:
        del np.user_scale


def test_numbers_by_their_bits_and_arrays_by_every_byte_mask_and_fill():
    assert describe(0.3) != describe(0.1 + 0.2) and describe(0.3) == describe(0.3)
    assert describe(1) != describe(1.0) != describe(True)
    assert describe(np.float32(0.3)) != describe(np.float64(0.3))
    long = np.zeros(2000)
    changed = long.copy()
    changed[1000] = 0.5
    assert repr(long) == repr(changed)  # numpy elides the middle
    assert describe(long) != describe(changed)
    assert describe(long.astype(np.float32)) != describe(long)
    assert describe(long.reshape(40, 50)) != describe(long)
    remasked = MASKED.copy()
    remasked.mask = [False, False, True]
    assert np.array_equal(np.asarray(remasked), np.asarray(MASKED))  # the data alone agree
    assert describe(remasked) != describe(MASKED)

    def masked(fill):
        return np.ma.masked_array([1.0, 2.0, 3.0], mask=[False, True, False], fill_value=fill)

    assert describe(masked(-1.0)) != describe(masked(1.0)) == describe(masked(1.0))
    assert describe(jnp.asarray(1.0)) != describe(jnp.asarray(1.0, dtype=jnp.float64) + 0.0 * 1)


def test_library_functions_by_name_and_version():
    text = describe(jnp.sin)
    assert text.startswith("jax.numpy.sin@") and jax.__version__ in text
    assert describe(np.float64).endswith("@" + np.__version__)
    with pytest.raises(UndescribableError, match="rand"):
        describe(np.random.rand)


def test_a_module_attribute_read_in_a_nested_function_counts():
    np.user_offset = 1.0
    try:

        def inner(rho):
            return rho + np.user_offset

        def outer(rho, p):
            return np.sin(rho) * inner(rho)

        before = describe(outer)
        np.user_offset = 1.5
        assert describe(outer) != before
    finally:
        del np.user_offset


def test_a_librarys_named_tuple_by_its_type_and_items():
    from spherejax._models.stops import Stop

    fields = Stop._fields
    first = Stop(*range(len(fields)))
    second = Stop(*range(1, len(fields) + 1))
    assert describe(first).startswith("spherejax._models.stops.Stop@")
    assert describe(first) != describe(second)
    assert described(Params(2.0))[0] is None  # a user's NamedTuple is not

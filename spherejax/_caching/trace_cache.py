"""Traces kept across processes, beside JAX's persistent compilation cache.

JAX's persistent cache spares a new process XLA's compiling, not JAX's tracing and lowering,
which take most of a warm start: 3-5 s for each solve a process meets (`simulate` of one model),
and three quarters of the test suite's time. `persistent_jit` is `equinox.filter_jit` whose
traces are kept too: the first concrete call of a function, for one structure and shape of its
arguments, exports it (`jax.export`, a StableHLO module) into `directory`, and every later
process loads that module instead of tracing. Both then compile the same module, so their
results agree to the last bit.

A trace is named by the function, the structure of its arguments with their static values, the
shapes and types of its arrays, the source of spherejax, the versions of Python and of the
libraries it traces through, and JAX's settings. A user's function among the static values (a
FunctionSurface's, a HeightField's, an event) is named by what it computes, as a sweep's store
names it (`fingerprint`): its code, closure, defaults and the globals it reads, so two
processes that define the same function share its trace and an edited one gets its own. A call
keeps to filter_jit (traced as usual, nothing written) where a trace could not be named safely:
under a transformation (a tracer among the arguments, as in `jax.grad` of `simulate`), with
arrays on a device other than the first, or with a static value that nothing pins down (an
object of a user's class, a function that reads a module outside the libraries).
"""

import functools
import hashlib
import importlib.metadata
import logging
import os
import pathlib
import platform
import threading
from collections.abc import Callable

import equinox as eqx
import jax
import numpy as np

from .fingerprint import LIBRARIES, _library_name, named_description

_LOG = logging.getLogger(__name__)
_SUFFIX = ".jaxexport"
KEPT_BYTES = 2**30
"""The traces kept at most, in bytes: past it, an export deletes the least recently used (each
one takes 0.1-1.3 MB, and a new version of spherejax or of a library names every trace anew)."""

directory: pathlib.Path | None = None
"""Where traces are kept; None (the default, for a library imported by a program that has not
called `runtime.use_compilation_cache`) keeps none."""
_loaded: dict[str, Callable] = {}
_refused: set[str] = set()


def use_directory(path: os.PathLike | None) -> None:
    """Keep traces in `path` (created if missing); None keeps none."""
    global directory
    directory = None if path is None else pathlib.Path(path)
    if directory is not None:
        directory.mkdir(parents=True, exist_ok=True)


@functools.cache
def _fingerprint() -> str:
    """Python's version, every source file of spherejax (in every folder, by its path in the
    package) and the traced libraries' versions."""
    digest = hashlib.sha256(f"python={platform.python_version()};".encode())
    package = pathlib.Path(__file__).parent.parent
    for source in sorted(package.rglob("*.py")):
        name = source.relative_to(package).as_posix().encode()
        digest.update(len(name).to_bytes(4, "little") + name)
        digest.update(len(source.read_bytes()).to_bytes(8, "little") + source.read_bytes())
    for name in sorted(LIBRARIES - {"spherejax"}):
        try:
            version = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            version = "absent"
        digest.update(f"{name}={version};".encode())
    return digest.hexdigest()


def _settings() -> str:
    flags = ("jax_enable_x64", "jax_numpy_rank_promotion", "jax_numpy_dtype_promotion",
             "jax_default_matmul_precision")  # fmt: skip
    values = [repr(getattr(jax.config, flag, None)) for flag in flags]
    values += [jax.default_backend(), os.environ.get("EQX_ON_ERROR", "")]
    return ";".join(values)


def _structure(treedef) -> str | None:
    data = treedef.node_data()
    if data is None:
        return "*"
    cls, aux = data
    name, aux_text = _library_name(cls), named_description(aux)
    children = [_structure(child) for child in treedef.children()]
    if name is None or aux_text is None or None in children:
        return None
    return f"{name}[{aux_text}]({','.join(children)})"


def _aval(leaf) -> jax.ShapeDtypeStruct | None:
    """The abstract value jit would trace an array leaf with: its sharding too where it is split
    over every device of this one process (a sweep's rows); None for a tracer or an array placed
    anywhere else."""
    if isinstance(leaf, jax.core.Tracer):
        return None
    if isinstance(leaf, jax.Array):
        sharding = leaf.sharding
        if jax.config.jax_default_device:
            return None
        if sharding.device_set == {jax.devices()[0]}:
            return jax.ShapeDtypeStruct(leaf.shape, leaf.dtype, weak_type=leaf.weak_type)
        split = isinstance(sharding, jax.sharding.NamedSharding) and jax.process_count() == 1
        if not split or sharding.device_set != set(jax.devices()):
            return None
        return jax.ShapeDtypeStruct(
            leaf.shape, leaf.dtype, weak_type=leaf.weak_type, sharding=sharding
        )
    return jax.ShapeDtypeStruct(np.shape(leaf), jax.dtypes.canonicalize_dtype(leaf.dtype))


def _key(fn: Callable, leaves: list, treedef) -> tuple[str | None, list]:
    """The trace's name (a hash; None where it has none) and the avals of the array leaves
    (None in place of each static leaf)."""
    avals = [_aval(leaf) if eqx.is_array(leaf) else None for leaf in leaves]
    if any(eqx.is_array(leaf) and aval is None for leaf, aval in zip(leaves, avals, strict=True)):
        return None, avals
    parts = [_library_name(fn), _structure(treedef), _fingerprint(), _settings()]
    for leaf, aval in zip(leaves, avals, strict=True):
        parts.append(named_description(leaf) if aval is None else str(aval))
    if None in parts:
        return None, avals
    return hashlib.sha256("\n".join(parts).encode()).hexdigest(), avals


def _named_as(fn: Callable, stand_in: Callable) -> Callable:
    """`stand_in` under `fn`'s name, which JAX's logs and compiled functions then carry."""

    def named(*arrays):
        return stand_in(*arrays)

    named.__name__, named.__qualname__ = fn.__name__, fn.__qualname__
    return named


def _export(fn: Callable, leaves: list, treedef, avals: list):
    def flat(*arrays):
        given = iter(arrays)
        full = [
            next(given) if aval is not None else leaf
            for leaf, aval in zip(leaves, avals, strict=True)
        ]
        return fn(*jax.tree.unflatten(treedef, full))

    # Only the jax and jaxlib that exported a trace load it (their versions are in its key), so
    # custom calls without a guarantee across versions (LAPACK's QR, for one) are allowed.
    every_custom_call = jax.export.DisabledSafetyCheck.custom_call("ALL")
    return jax.export.export(jax.jit(_named_as(fn, flat)), disabled_checks=[every_custom_call])(
        *[aval for aval in avals if aval is not None]
    )


def _loaded_or_exported(key: str, fn: Callable, leaves: list, treedef, avals: list):
    """The compiled call of the kept trace `key`, exported (and kept) first if it is missing;
    None where this trace cannot be exported (its outputs are not arrays, it holds a host
    callback): the caller traces it as usual."""
    path = directory / f"{key}{_SUFFIX}"
    refused = path.with_suffix(".refused")
    if key in _refused or refused.exists():
        _refused.add(key)
        return None
    exported = None
    if path.exists():
        try:
            exported = jax.export.deserialize(bytearray(path.read_bytes()))
            os.utime(path)  # used now: the last to be pruned
        except Exception:  # a file cut short, or pruned meanwhile: export it again
            _LOG.debug("discarding the unreadable trace %s", path)
    if exported is None:
        try:
            exported = _export(fn, leaves, treedef, avals)
            blob = exported.serialize()
        except Exception as error:  # noqa: BLE001 - any failure keeps to filter_jit
            _LOG.debug("%s is traced as usual: %s", _library_name(fn), error)
            _refused.add(key)
            _kept(refused, b"")
            return None
        _kept(path, blob)
        _prune(directory)
        # What a later process loads: serialising drops the outputs' weak types, for one.
        exported = jax.export.deserialize(blob)
    _loaded[key] = jax.jit(_named_as(fn, exported.call))
    return _loaded[key]


def _kept(path: pathlib.Path, data: bytes) -> None:
    """Write `path` whole or not at all (a process that reads it meanwhile sees the old file or
    none); a folder that cannot be written keeps nothing, and the call goes on."""
    partial = path.with_suffix(f".{os.getpid()}-{threading.get_ident()}.partial")
    try:
        partial.write_bytes(data)
        os.replace(partial, path)
    except OSError as error:
        _LOG.debug("cannot keep %s: %s", path, error)


def _prune(folder: pathlib.Path, kept_bytes: int | None = None) -> None:
    """Delete the least recently used traces in `folder` beyond `kept_bytes` (KEPT_BYTES)."""
    kept_bytes = KEPT_BYTES if kept_bytes is None else kept_bytes
    try:
        traces = [(path.stat(), path) for path in folder.glob(f"*{_SUFFIX}")]
        traces.sort(key=lambda trace: trace[0].st_mtime, reverse=True)
        total = 0
        for stat, path in traces:
            total += stat.st_size
            if total > kept_bytes:
                path.unlink(missing_ok=True)
    except OSError as error:  # another process pruning at once, a folder not ours to write
        _LOG.debug("cannot prune %s: %s", folder, error)


def persistent_jit(fn: Callable) -> Callable:
    """`equinox.filter_jit(fn)` whose traces are kept in `directory` (see the module's text).

    `fn` takes positional arguments (pytrees of arrays and static values) and returns a pytree
    of arrays made of tuples, lists and dicts; other outputs keep to filter_jit.
    """
    jitted = eqx.filter_jit(fn)

    @functools.wraps(fn)
    def call(*args):
        if directory is None:
            return jitted(*args)
        leaves, treedef = jax.tree.flatten(args)
        key, avals = _key(fn, leaves, treedef)
        if key is None:
            _LOG.debug(
                "%s is traced as usual: its arguments hold a tracer or a value nothing pins down",
                fn.__qualname__,
            )
            return jitted(*args)
        run = _loaded.get(key) or _loaded_or_exported(key, fn, leaves, treedef, avals)
        if run is None:
            return jitted(*args)
        return run(*[leaf for leaf, aval in zip(leaves, avals, strict=True) if aval is not None])

    call.lower = jitted.lower  # what filter_jit lowers, for a look at its module
    return call

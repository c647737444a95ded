"""A fingerprint of a sweep's inputs, so that a store resumes only its own sweep, and the
descriptions that name a kept trace (`trace_cache`).

The model's arrays are hashed by value. Its static callables (the function of a FunctionSurface
or a HeightField) are hashed by what they compute: their qualified name, their byte code and
constants (nested functions included), their defaults, the values their closure captures and the
globals they and their nested functions read. A callable whose behaviour cannot be pinned down
that way (an object with no stable description) makes the sweep unfingerprintable: it cannot
resume, and says so. A trace is named more strictly (`named_description`): every module a
function reads must be a library's, and every object a library's type.
"""

import dataclasses
import functools
import hashlib
import re
import types
import uuid

import jax
import numpy as np

_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")
LIBRARIES = frozenset(
    {"jax", "jaxlib", "numpy", "scipy", "equinox", "interpax", "spherejax", "diffrax",
     "optimistix", "lineax", "optax"}
)  # fmt: skip
"""Packages whose functions are named, not hashed: their code is fixed by their version."""


def _library_name(value) -> str | None:
    module = getattr(value, "__module__", None) or ""
    name = getattr(value, "__qualname__", None) or getattr(value, "__name__", None)
    if name and module.split(".")[0] in LIBRARIES | {"builtins", "math"}:
        return f"{module}.{name}"
    return None


class UnfingerprintableError(ValueError):
    """A model holds a callable whose behaviour cannot be hashed."""


def _describe(value, seen: set[int], named_only: bool = False) -> str:
    """A stable description of a value a function depends on (never an address). A function is
    described by what it computes (`_function`). With `named_only`, a value whose behaviour
    that does not pin down (a module outside LIBRARIES, an object or class of a user's type) is
    unfingerprintable rather than described by its text."""

    def describe(item) -> str:
        return _describe(item, seen, named_only)

    if isinstance(value, (bool, int, float, complex, str, bytes, type(None))):
        return repr(value)
    if isinstance(value, (np.ndarray, np.generic, jax.Array)):
        array = np.asarray(value)
        return f"array{array.shape}{array.dtype}:{hashlib.sha256(array.tobytes()).hexdigest()}"
    if isinstance(value, (tuple, list)):
        return type(value).__name__ + "(" + ",".join(describe(v) for v in value) + ")"
    if isinstance(value, (set, frozenset)):
        return type(value).__name__ + "(" + ",".join(sorted(describe(v) for v in value)) + ")"
    if isinstance(value, dict):
        items = sorted((repr(k), describe(v)) for k, v in value.items())
        return "dict(" + ",".join(f"{k}:{v}" for k, v in items) + ")"
    if isinstance(value, jax.sharding.Mesh):  # callable (a context), named by its devices
        devices = ",".join(f"{device.platform}:{device.id}" for device in value.devices.flat)
        return f"Mesh({devices};{value.axis_names};{value.axis_types})"
    if isinstance(value, types.ModuleType):
        if named_only and value.__name__.split(".")[0] not in LIBRARIES | {"math"}:
            raise UnfingerprintableError(f"module {value.__name__} is not a library")
        return f"module {value.__name__}"
    name = _library_name(value) if callable(value) else None
    if name is not None and "<" not in name:  # a library's closure is described by its values
        return name
    if isinstance(value, functools.partial):
        parts = (value.func, value.args, value.keywords)
        return "partial(" + ",".join(describe(p) for p in parts) + ")"
    if isinstance(value, types.FunctionType):
        return _function(value, seen, named_only)
    if isinstance(value, types.CodeType):
        return _code(value, seen, named_only)
    if named_only:
        cls, text = _library_name(type(value)), repr(value)
        if callable(value) or cls is None or _ADDRESS.search(text):
            raise UnfingerprintableError(f"{text} is not named by a library")
        if dataclasses.is_dataclass(value):  # an equinox module prints its arrays' shapes only
            fields = (
                f"{f.name}={describe(getattr(value, f.name, None))}"
                for f in dataclasses.fields(value)
            )
            return f"{cls}(" + ",".join(fields) + ")"
        return f"{cls}:{text}"
    if hasattr(value, "__wrapped__"):  # jax.jit and functools.wraps keep the original
        return "wrapped " + describe(value.__wrapped__)
    if isinstance(value, (types.BuiltinFunctionType, type)) or callable(value):
        name = getattr(value, "__qualname__", None)
        module = getattr(value, "__module__", None)
        if name and module and not isinstance(value, types.MethodType):
            return f"{module}.{name}"
    text = repr(value)
    if _ADDRESS.search(text):
        raise UnfingerprintableError(f"cannot fingerprint {text}")
    return f"{type(value).__qualname__}:{text}"


def named_description(value) -> str | None:
    """A description of a static value that pins down everything it holds: plain values, arrays
    (by value), the functions, classes and objects of LIBRARIES, and functions described by their
    code, closures and the globals they read, each of those pinned down the same way; None for a
    value that holds anything else (a user's class or object, a module outside LIBRARIES)."""
    try:
        return _describe(value, set(), named_only=True)
    except Exception:  # noqa: BLE001 - whatever a user's value raises, it is not named
        return None


def _code(code: types.CodeType, seen: set[int], named_only: bool) -> str:
    consts = ",".join(_describe(c, seen, named_only) for c in code.co_consts)
    return f"code {code.co_name}:{code.co_code.hex()}:{consts}:{code.co_names}"


def _global_names(code: types.CodeType) -> dict[str, None]:
    """The names `code` and then the functions nested in it may read as globals, in order
    (attribute names among them, which a lookup in the globals skips)."""
    names = dict.fromkeys(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _global_names(const)
    return names


def _function(fn: types.FunctionType, seen: set[int], named_only: bool) -> str:
    if id(fn) in seen:  # recursion, or a function reached twice
        return f"function {fn.__module__}.{fn.__qualname__}"
    seen.add(id(fn))
    parts = [f"function {fn.__module__}.{fn.__qualname__}", _code(fn.__code__, seen, named_only)]
    parts.append(_describe(fn.__defaults__, seen, named_only))
    parts.append(_describe(fn.__kwdefaults__, seen, named_only))
    for cell in fn.__closure__ or ():
        try:
            contents = cell.cell_contents
        except ValueError:  # a cell not yet filled: what it will hold is unknown
            raise UnfingerprintableError(f"{fn.__qualname__} closes over an empty cell") from None
        parts.append(_describe(contents, seen, named_only))
    for name in _global_names(fn.__code__):  # the globals it and its nested code read
        if name in fn.__globals__:
            parts.append(f"{name}={_describe(fn.__globals__[name], seen, named_only)}")
    return "|".join(parts)


def _static_callables(node) -> list:
    """Every callable held in a static field anywhere in an equinox module tree."""
    found = []
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        for field in dataclasses.fields(node):
            value = getattr(node, field.name, None)
            if field.metadata.get("static", False) and callable(value):
                found.append(value)
            else:
                found.extend(_static_callables(value))
    elif isinstance(node, (tuple, list)):
        for value in node:
            found.extend(_static_callables(value))
    elif isinstance(node, dict):
        for value in node.values():
            found.extend(_static_callables(value))
    return found


def fingerprint(model, y0s, params, settings, *, resume: bool, events=()) -> str:
    """A hash of every input that determines the result of a sweep.

    **Arguments:** the sweep's `model`, `y0s`, `params` (path -> values) and `settings`;
    `resume`: whether the sweep means to resume; `events`, its stop conditions (hashed like the
    model's callables). A model or event whose callables cannot be fingerprinted
    raises `UnfingerprintableError` when resuming, and gets a fingerprint no later sweep matches
    otherwise.
    """
    digest = hashlib.sha256()
    leaves, treedef = jax.tree.flatten(model)
    digest.update(_ADDRESS.sub("", str(treedef)).encode())
    try:
        for fn in (*_static_callables(model), *events):
            digest.update(_describe(fn, set()).encode())
    except UnfingerprintableError as error:
        if resume:
            raise UnfingerprintableError(
                f"this sweep cannot resume: {error}, a callable of the model or an event, so a "
                "store could not tell this sweep from another; pass resume=False (or use a fresh "
                "store)."
            ) from None
        digest.update(uuid.uuid4().bytes)
    for array in (*leaves, y0s, *(params[path] for path in sorted(params))):
        digest.update(np.ascontiguousarray(np.asarray(array, dtype=float)).tobytes())
    digest.update(repr((sorted(params), settings)).encode())
    return digest.hexdigest()

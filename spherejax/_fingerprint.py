"""A fingerprint of a sweep's inputs, so that a store resumes only its own sweep.

The model's arrays are hashed by value. Its static callables (the function of a FunctionSurface
or a HeightField) are hashed by what they compute: their qualified name, their byte code and
constants (nested functions included), their defaults, the values their closure captures and the
globals they read. A callable whose behaviour cannot be pinned down that way (an object with no
stable description) makes the sweep unfingerprintable: it cannot resume, and says so.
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
    """A stable description of a value a function depends on (never an address). With
    `named_only`, a value that holds code outside LIBRARIES (a user's function or class, a
    closure, an object of a user's type) is unfingerprintable rather than hashed."""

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
    if isinstance(value, types.ModuleType) and not named_only:
        return f"module {value.__name__}"
    name = _library_name(value) if callable(value) else None
    if name is not None and not (named_only and "<" in name):  # a closure names no values
        return name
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
    if isinstance(value, functools.partial):
        parts = (value.func, value.args, value.keywords)
        return "partial(" + ",".join(describe(p) for p in parts) + ")"
    if isinstance(value, types.FunctionType):
        return _function(value, seen)
    if isinstance(value, types.CodeType):
        return _code(value, seen)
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
    """A description of a static value that names everything it holds: plain values, arrays
    (by value) and the functions, classes and objects of LIBRARIES; None for a value that holds
    a user's code, which only its behaviour, not a name, could describe."""
    try:
        return _describe(value, set(), named_only=True)
    except UnfingerprintableError:
        return None


def _code(code: types.CodeType, seen: set[int]) -> str:
    consts = ",".join(_describe(c, seen) for c in code.co_consts)
    return f"code {code.co_name}:{code.co_code.hex()}:{consts}:{code.co_names}"


def _function(fn: types.FunctionType, seen: set[int]) -> str:
    if id(fn) in seen:  # recursion, or a function reached twice
        return f"function {fn.__module__}.{fn.__qualname__}"
    seen.add(id(fn))
    parts = [f"function {fn.__module__}.{fn.__qualname__}", _code(fn.__code__, seen)]
    parts.append(_describe(fn.__defaults__, seen))
    parts.append(_describe(fn.__kwdefaults__, seen))
    for cell in fn.__closure__ or ():
        parts.append(_describe(cell.cell_contents, seen))
    for name in fn.__code__.co_names:  # the globals it reads (attribute names are skipped)
        if name in fn.__globals__:
            parts.append(f"{name}={_describe(fn.__globals__[name], seen)}")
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

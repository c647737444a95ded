"""One describer for what a kept trace and a sweep's store are named by (`describe`), and a
sweep's fingerprint made with it.

A value is described exactly by what determines its behaviour, or not at all:

- numbers by their bits, strings and bytes by their contents;
- arrays by dtype, shape and bytes (a masked array with its mask and fill value); an array of
  Python objects is not described;
- tuples, lists, sets and dicts (of exactly those types, or a library's NamedTuple) by their
  items;
- the functions and classes of LIBRARIES by qualified name and the library's version (a few that
  read files or draw random numbers are refused: what they return is not fixed by their name);
- a library's equinox module or dataclass by its type and fields;
- a user's function by what it computes: its qualified name, byte code and constants (nested
  functions included), its defaults, the values its closure captures and the globals it and its
  nested functions read; a library module among those globals by the attributes they read of it.

Anything else (a user's object, class or module, a library object that is not a dataclass, a
`jax.jit` of a user's function, a bound method, a tracer) raises `UndescribableError`, whose
message names the value. Nothing is described by its `repr`.
"""

import builtins
import dataclasses
import enum
import functools
import hashlib
import importlib.metadata
import platform
import re
import types
import uuid

import jax
import numpy as np

LIBRARIES = frozenset(
    {"jax", "jaxlib", "numpy", "scipy", "equinox", "interpax", "spherejax", "diffrax",
     "optimistix", "lineax", "optax"}
)  # fmt: skip
"""Packages whose functions are named, not hashed: their code is fixed by their version."""
_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")
_STANDARD = frozenset({"builtins", "math"})
_IMPURE = frozenset(
    {"builtins.open", "builtins.input", "builtins.eval", "builtins.exec", "builtins.compile",
     "builtins.getattr", "builtins.setattr", "builtins.delattr", "builtins.globals",
     "builtins.locals", "builtins.vars", "builtins.__import__", "builtins.id",
     "numpy.load", "numpy.loadtxt", "numpy.genfromtxt", "numpy.fromfile", "numpy.memmap",
     "numpy.fromregex"}
)  # fmt: skip
"""Functions whose result their name does not fix (they read files, the process's state or
attributes by a computed name)."""


class UndescribableError(ValueError):
    """A value that nothing describes exactly; the message names it."""


@functools.cache
def _version(root: str) -> str:
    if root in _STANDARD:
        return f"python {platform.python_version()}"
    try:
        return importlib.metadata.version(root)
    except importlib.metadata.PackageNotFoundError:
        return "absent"


def _library_name(value) -> str | None:
    """`module.qualname` of a function or class of LIBRARIES (or of Python's builtins and
    math), else None."""
    module = getattr(value, "__module__", None) or ""
    name = getattr(value, "__qualname__", None) or getattr(value, "__name__", None)
    if name and module.split(".")[0] in LIBRARIES | _STANDARD:
        return f"{module}.{name}"
    return None


def _named(value) -> str:
    name = _library_name(value)
    if name is None or "<" in name or isinstance(value, types.MethodType):
        raise UndescribableError(f"{_label(value)} is not a function or class of a library")
    if name in _IMPURE or name.startswith("numpy.random."):
        raise UndescribableError(f"{name} is impure: its result is not fixed by its name")
    return f"{name}@{_version(name.split('.')[0])}"


def _label(value) -> str:
    """A short name of a value for a message (never its description)."""
    kind = type(value)
    name = getattr(value, "__qualname__", None)
    what = f"{kind.__module__}.{kind.__qualname__}"
    return f"{name} (a {what})" if isinstance(name, str) else f"an object of type {what}"


def _array(value) -> str:
    if isinstance(value, jax.core.Tracer):
        raise UndescribableError("a traced value (a tracer) has no fixed contents")
    array = np.asarray(value)
    if array.dtype.hasobject:
        raise UndescribableError(f"an array of dtype {array.dtype} holds Python objects")
    weak = "weak" if isinstance(value, jax.Array) and value.weak_type else ""
    data = np.ascontiguousarray(array).tobytes()
    text = f"array{array.shape}{array.dtype.str}{weak}:{hashlib.sha256(data).hexdigest()}"
    if isinstance(value, np.ma.MaskedArray):
        mask = np.ascontiguousarray(np.ma.getmaskarray(value)).tobytes()
        fill = _array(np.asarray(value.fill_value))
        text += f":mask {hashlib.sha256(mask).hexdigest()}:fill {fill}"
    return text


def _plain(value) -> str | None:
    """A number, string, bytes or None by its exact contents; None for anything else."""
    kind = type(value)
    if kind is float:
        return f"float:{value.hex()}"
    if kind is complex:
        return f"complex:{value.real.hex()},{value.imag.hex()}"
    if kind in (bool, int, str, bytes, type(None)):
        return f"{kind.__name__}:{value!r}"  # exact for these types
    return None


def describe(value, _seen: set | None = None) -> str:
    """The exact description of `value` (see the module's text).

    **Arguments:** `value`, any Python value.

    **Returns:** a string that two values share only when they behave alike.

    **Raises:** `UndescribableError` (a ValueError) naming the value nothing describes.
    """
    seen = set() if _seen is None else _seen
    plain = _plain(value)
    if plain is not None:
        return plain
    if isinstance(value, (np.ndarray, np.generic, jax.Array)):
        return _array(value)
    if isinstance(value, np.dtype):
        return f"dtype:{value.descr}"
    kind = type(value)
    if kind in (tuple, list):
        return f"{kind.__name__}(" + ",".join(describe(v, seen) for v in value) + ")"
    if isinstance(value, tuple) and _library_name(kind) is not None:  # a library's NamedTuple
        return f"{_named(kind)}(" + ",".join(describe(v, seen) for v in value) + ")"
    if kind in (set, frozenset):
        return f"{kind.__name__}(" + ",".join(sorted(describe(v, seen) for v in value)) + ")"
    if kind is dict:
        items = sorted(f"{describe(k, seen)}:{describe(v, seen)}" for k, v in value.items())
        return "dict(" + ",".join(items) + ")"
    if isinstance(value, jax.sharding.Mesh):  # callable (a context), named by its devices
        devices = ",".join(f"{device.platform}:{device.id}" for device in value.devices.flat)
        return f"Mesh({devices};{value.axis_names};{value.axis_types})"
    if kind is functools.partial:
        parts = (value.func, value.args, value.keywords)
        return "partial(" + ",".join(describe(p, seen) for p in parts) + ")"
    if kind is types.FunctionType:  # a library's, by name; a user's (or a closure), by code
        name = _library_name(value)
        return _named(value) if name and "<" not in name else _function(value, seen)
    if kind is types.CodeType:
        return _code(value, seen)
    if isinstance(value, type) or (callable(value) and not dataclasses.is_dataclass(value)):
        return _named(value)
    return _library_object(value, seen)


def _library_object(value, seen: set) -> str:
    """An enum member, a dataclass (an equinox module) by its fields, or an object that holds
    nothing (a sentinel), of a library's type."""
    cls = _named(type(value))
    if isinstance(value, enum.Enum):
        return f"{cls}.{value.name}"
    if not dataclasses.is_dataclass(value):
        try:
            stateless = not vars(value)
        except TypeError:  # no __dict__: what it holds, if anything, is in slots
            stateless = False
        if stateless:  # a sentinel, say: its type is all there is to it
            return f"{cls}()"
        raise UndescribableError(f"{_label(value)} has no exact description")
    fields = (
        f"{f.name}={describe(getattr(value, f.name), seen)}" for f in dataclasses.fields(value)
    )
    return f"{cls}(" + ",".join(fields) + ")"


def _code(code: types.CodeType, seen: set) -> str:
    consts = ",".join(describe(c, seen) for c in code.co_consts)
    return f"code {code.co_name}:{code.co_code.hex()}:{consts}:{code.co_names}"


def _global_names(code: types.CodeType) -> dict[str, None]:
    """The names `code` and then the functions nested in it may read as globals or attributes,
    in order."""
    names = dict.fromkeys(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _global_names(const)
    return names


def _module(module: types.ModuleType, names: dict[str, None], seen: set) -> str:
    """A library module by its name and the attributes among `names` it holds (each described,
    so a value kept on a library module counts)."""
    if module.__name__.split(".")[0] not in LIBRARIES | _STANDARD:
        raise UndescribableError(f"module {module.__name__} is not a library")
    marker = (id(module), tuple(names))  # another function may read other attributes of it
    if marker in seen:
        return f"module {module.__name__}"
    seen.add(marker)
    parts = []
    for name in names:
        if name in vars(module):
            value = vars(module)[name]
            text = _module(value, names, seen) if isinstance(value, types.ModuleType) else None
            parts.append(f"{name}={text or _within(module.__name__, name, value, seen)}")
    return f"module {module.__name__}(" + ",".join(parts) + ")"


def _within(owner: str, name: str, value, seen: set) -> str:
    try:
        return describe(value, seen)
    except UndescribableError as error:
        raise UndescribableError(f"{owner}.{name}: {error}") from None


def _function(fn: types.FunctionType, seen: set) -> str:
    title = f"function {fn.__module__}.{fn.__qualname__}"
    if id(fn) in seen:  # recursion, or a function reached twice
        return title
    seen.add(id(fn))
    owner = fn.__qualname__
    parts = [title, _within(owner, "<code>", fn.__code__, seen)]
    parts.append(_within(owner, "<defaults>", (fn.__defaults__, fn.__kwdefaults__), seen))
    for name, cell in zip(fn.__code__.co_freevars, fn.__closure__ or (), strict=True):
        try:
            contents = cell.cell_contents
        except ValueError:  # a cell not yet filled: what it will hold is unknown
            raise UndescribableError(f"{owner} closes over an empty cell ({name})") from None
        parts.append(f"{name}={_within(owner, name, contents, seen)}")
    names = _global_names(fn.__code__)
    for name in names:  # the globals it and its nested code read
        if name in fn.__globals__:
            value = fn.__globals__[name]
            if isinstance(value, types.ModuleType):
                try:
                    text = _module(value, names, seen)
                except UndescribableError as error:
                    raise UndescribableError(f"{owner} reads {name}: {error}") from None
            else:
                text = _within(owner, name, value, seen)
            parts.append(f"{name}={text}")
        elif f"builtins.{name}" in _IMPURE and name in vars(builtins):
            raise UndescribableError(f"{owner} reads builtins.{name}, which is impure")
    return "|".join(parts)


def described(value) -> tuple[str | None, str | None]:
    """`(describe(value), None)`, or `(None, the reason)` for a value nothing describes (a
    value whose inspection itself raises, an unprintable object say, is not described)."""
    try:
        return describe(value), None
    except UndescribableError as error:
        return None, str(error)
    except Exception as error:  # noqa: BLE001 - whatever a user's value raises, it is undescribed
        return None, f"{_label(value)} could not be inspected ({type(error).__name__})"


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


def fingerprint(model, y0s, params, settings, *, events=()) -> dict[str, str]:
    """A hash of every input that determines the result of a sweep, for its store's manifest.

    **Arguments:** the sweep's `model`, `y0s`, `params` (path -> values) and `settings`;
    `events`, its stop conditions (described like the model's callables).

    **Returns:** `{"inputs_sha256": hash}`; where a callable of the model or an event holds a
    value nothing describes, the hash is one no later sweep matches and `"not_resumable"` says
    which value it is (`SweepStore.open` then refuses to resume the store).
    """
    digest = hashlib.sha256()
    leaves, treedef = jax.tree.flatten(model)
    digest.update(_structure_text(treedef).encode())
    reason = None
    for fn in (*_static_callables(model), *events):
        text, reason = described(fn)
        if text is None:
            break
        digest.update(text.encode())
    for array in (*leaves, y0s, *(params[path] for path in sorted(params))):
        digest.update(_array(np.asarray(array)).encode())
    digest.update(describe((sorted(params), settings)).encode())
    if reason is not None:
        digest.update(uuid.uuid4().bytes)
        return {"inputs_sha256": digest.hexdigest(), "not_resumable": reason}
    return {"inputs_sha256": digest.hexdigest()}


def _structure_text(treedef) -> str:
    """The model's tree structure without object addresses."""
    return _ADDRESS.sub("", str(treedef))

"""Objects to a JSON tree plus named arrays and back, through an explicit registry of classes.

Every node of the tree is plain JSON: null, a bool, an int, a string, or an object with one
tag: {"float": hex}, {"array": key, "kind": "jax" | "numpy"}, {"tuple": [...]}, {"list": [...]},
{"dict": [[key, node], ...]}, {"enum": name, "member": name}, {"class": name, "fields": {...}}
or {"function": path, "fingerprint": digest}. A class is looked up by its name in `CLASSES`
only, and rebuilt through its own constructor (which checks it), from its fields by name. A
function is never stored: with `functions="by_name"` its path in the object and a fingerprint
of what it computes are, and the function itself is passed back to `load`.
"""

import dataclasses
import enum
import hashlib
import types
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from .._caching.fingerprint import described
from .._core.status import Status
from .._fit.result import FitResult
from .._fit.verdict import FitVerdict
from .._models.ball import RollingBall
from .._models.contact import ContactBall
from .._models.drag import PowerSeriesDrag
from .._models.polar import RollingSphere
from .._surfaces.grid import GridSurface
from .._surfaces.height_field import HeightField, Paraboloid, Revolution
from .._surfaces.profiles import FunctionSurface, PowerSumSurface, PowerSurface
from .._surfaces.rotating import Rotating
from .._sweep.config import SweepConfig

CLASSES: dict[str, type] = {
    cls.__name__: cls
    for cls in (
        RollingSphere, RollingBall, ContactBall, PowerSeriesDrag, PowerSurface, PowerSumSurface,
        FunctionSurface, HeightField, Paraboloid, Revolution, GridSurface, Rotating,
        FitResult, SweepConfig,
    )
}  # fmt: skip
"""The classes a file may name: the library's models, surfaces, drags, fits and sweeps."""
ENUMS: dict[str, type[enum.Enum]] = {cls.__name__: cls for cls in (Status, FitVerdict)}


def fingerprint(fn: Callable, path: str) -> str:
    """A digest of what `fn` computes (its code, closure and the globals it reads)."""
    description, reason = described(fn)
    if description is None:
        raise ValueError(
            f"{path} ({_name(fn)}) cannot be fingerprinted ({reason}), so a loaded file could "
            "not check it."
        )
    return hashlib.sha256(description.encode()).hexdigest()


def _name(fn) -> str:
    return fn.__qualname__ if isinstance(fn, types.FunctionType) else type(fn).__name__


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


@dataclasses.dataclass
class Encoder:
    """Collects the arrays and function records of one object while encoding it."""

    functions: str  # "refuse" or "by_name"
    arrays: dict = dataclasses.field(default_factory=dict)
    records: dict = dataclasses.field(default_factory=dict)

    def encode(self, value, path: str = ""):
        if value is None or isinstance(value, (bool, str)):
            return value
        if isinstance(value, enum.Enum):
            if ENUMS.get(type(value).__name__) is not type(value):
                raise ValueError(f"{path or 'the object'}: {type(value).__name__} is not savable.")
            return {"enum": type(value).__name__, "member": value.name}
        if isinstance(value, (np.ndarray, np.generic, jax.Array)):
            array = np.asarray(value)
            if array.dtype.kind not in "biuf":
                raise ValueError(f"{path}: an array of dtype {array.dtype} cannot be saved.")
            key = f"a{len(self.arrays)}"
            self.arrays[key] = np.array(array, order="C")  # 0-d stays 0-d
            kind = "jax" if isinstance(value, jax.Array) else "numpy"
            return {"array": key, "kind": "scalar" if isinstance(value, np.generic) else kind}
        if isinstance(value, int):
            return value
        if isinstance(value, float):
            return {"float": value.hex()}
        if isinstance(value, (tuple, list)):
            items = [self.encode(v, f"{path}[{i}]") for i, v in enumerate(value)]
            return {type(value).__name__: items}
        if isinstance(value, dict):
            if not all(isinstance(k, str) for k in value):
                raise ValueError(f"{path}: only dicts with string keys can be saved.")
            return {"dict": [[k, self.encode(v, _join(path, k))] for k, v in value.items()]}
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return self._instance(value, path)
        if callable(value):
            return self._function(value, path)
        raise ValueError(f"{path or 'the object'}: a {type(value).__name__} cannot be saved.")

    def _instance(self, value, path: str):
        name = type(value).__name__
        if CLASSES.get(name) is not type(value):
            raise ValueError(
                f"{path or 'the object'}: {name} is not one of the classes sj.save knows "
                f"({', '.join(sorted(CLASSES))})."
            )
        fields = {f.name: self.encode(getattr(value, f.name), _join(path, f.name))
                  for f in dataclasses.fields(value)}  # fmt: skip
        return {"class": name, "fields": fields}

    def _function(self, fn, path: str):
        if self.functions != "by_name":
            raise ValueError(
                f"{path} holds the function {_name(fn)}, which cannot be saved as data; pass "
                'functions="by_name" to record its path and fingerprint, and give it back to '
                f"sj.load(path, functions={{{path!r}: {_name(fn)}}})."
            )
        self.records[path] = fingerprint(fn, path)
        return {"function": path, "fingerprint": self.records[path]}


@dataclasses.dataclass
class Decoder:
    """Rebuilds an object from its tree, its arrays and the functions passed back."""

    arrays: dict
    functions: dict

    def decode(self, node):
        if node is None or isinstance(node, (bool, str, int)):
            return node
        if not isinstance(node, dict) or len(node) not in (1, 2):
            raise ValueError(f"a node {str(node)[:60]!r} is not of the format.")
        if "float" in node:
            return float.fromhex(node["float"])
        if "array" in node:
            array, kind = self.arrays[node["array"]], node["kind"]
            if kind == "scalar":
                return array[()]
            return jnp.asarray(array) if kind == "jax" else np.array(array)
        if "tuple" in node or "list" in node:
            items = [self.decode(v) for v in node.get("tuple", node.get("list"))]
            return tuple(items) if "tuple" in node else items
        if "dict" in node:
            return {str(k): self.decode(v) for k, v in node["dict"]}
        if "enum" in node:
            if node["enum"] not in ENUMS:
                raise ValueError(f"unknown enumeration {node['enum']!r}.")
            return ENUMS[node["enum"]][node["member"]]
        if "class" in node:
            return self._instance(node)
        if "function" in node:
            return self.functions[node["function"]]
        raise ValueError(f"a node with keys {sorted(node)} is not of the format.")

    def _instance(self, node):
        name = node["class"]
        if name not in CLASSES:
            raise ValueError(
                f"the file names the class {name!r}, which is not one of the library's classes "
                f"sj.load knows ({', '.join(sorted(CLASSES))})"
            )
        fields = {key: self.decode(value) for key, value in node["fields"].items()}
        return CLASSES[name](**fields)


def function_paths(node) -> dict[str, str]:
    """{path: fingerprint} of every function record in a tree."""
    found = {}
    if isinstance(node, dict):
        if "function" in node and "fingerprint" in node:
            found[node["function"]] = node["fingerprint"]
        for value in node.values():
            found.update(function_paths(value))
    elif isinstance(node, list):
        for value in node:
            found.update(function_paths(value))
    return found

"""Model parameters by path into the model pytree ("surface.a", "k", "drag.coeffs").

Sweeps batch a model over such paths and fits optimise them; both read, replace and validate
parameters through the functions here.
"""

import dataclasses
from collections.abc import Mapping

import equinox as eqx
import jax.numpy as jnp

from .._core.types import Array, ArrayLike
from .abstract import AbstractModel


def parameter_paths(model: eqx.Module) -> tuple[str, ...]:
    """Every array parameter of the model as a dotted path, e.g. ("surface.a", ..., "k", "g").

    **Arguments:** `model`, an `AbstractModel` (or any equinox module).

    **Returns:** the paths in field order; static fields and None are left out.
    """
    paths = []
    for field in dataclasses.fields(model):
        if field.metadata.get("static", False):
            continue
        value = getattr(model, field.name)
        if isinstance(value, eqx.Module):
            paths.extend(f"{field.name}.{sub}" for sub in parameter_paths(value))
        elif isinstance(value, Mapping):
            paths.extend(f"{field.name}.{key}" for key, v in value.items() if eqx.is_array(v))
        elif eqx.is_array(value):
            paths.append(field.name)
    return tuple(paths)


def _walk(model: eqx.Module, path: str):
    node = model
    for name in path.split("."):
        node = node[name] if isinstance(node, Mapping) else getattr(node, name)
    return node


def _split_index(path: str) -> tuple[str, int | None]:
    """("drag.coeffs", 0) for "drag.coeffs[0]", (path, None) for a path without an index."""
    if path.endswith("]") and "[" in path:
        base, index = path[:-1].split("[", 1)
        if index.isdigit():
            return base, int(index)
    return path, None


def get_parameter(model: eqx.Module, path: str) -> Array:
    """The parameter of `model` at the dotted `path` (a ValueError names the valid paths).

    A path may end in an index, "drag.coeffs[0]": one element of a 1-D array parameter (the
    names of a fit's `stderr`).
    """
    base, index = _split_index(path)
    try:
        node = _walk(model, base)
    except (AttributeError, KeyError, TypeError):
        node = None
    if eqx.is_array(node) and index is not None:
        node = node[index] if node.ndim == 1 and index < node.shape[0] else None
    if not eqx.is_array(node):
        raise ValueError(
            f"{path!r} is not a parameter of this model; its parameters are "
            f"{', '.join(parameter_paths(model))} (an element of an array one as "
            f'"path[i]").'
        )
    return node


def with_parameters(model: eqx.Module, values: Mapping[str, ArrayLike]) -> eqx.Module:
    """A copy of `model` with the parameters at the given paths replaced (as float arrays);
    an indexed path ("drag.coeffs[0]") replaces one element (along the last axis of a
    batch of values).

    No validation happens here, so that it works under jit and vmap; see `check_parameters`.
    """
    if not values:
        return model
    for path in values:
        get_parameter(model, path)
    new = {}
    for path, value in values.items():
        base, index = _split_index(path)
        value = jnp.asarray(value, dtype=float)
        if index is None:
            new[base] = value
            continue
        array = new.get(base, _walk(model, base))
        array = jnp.broadcast_to(
            array, jnp.broadcast_shapes(array.shape[:-1], value.shape) + array.shape[-1:]
        )
        new[base] = array.at[..., index].set(value)
    paths = tuple(new)
    return eqx.tree_at(lambda m: [_walk(m, path) for path in paths], model, list(new.values()))


def _run_checks(module: eqx.Module) -> None:
    for field in dataclasses.fields(module):
        value = getattr(module, field.name, None)
        if isinstance(value, eqx.Module):
            _run_checks(value)
    for cls in type(module).__mro__:
        check = cls.__dict__.get("__check_init__")
        if check is not None:
            check(module)


def check_parameters(model: AbstractModel, values: Mapping[str, ArrayLike]) -> None:
    """Raise ValueError unless every value (of any shape) is allowed at its path.

    The checks are the constructors' own (`__check_init__` of the model, surface and drag),
    applied elementwise to the model carrying the arrays of values.
    """
    _run_checks(with_parameters(model, values))

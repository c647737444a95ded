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


def get_parameter(model: eqx.Module, path: str) -> Array:
    """The parameter of `model` at the dotted `path` (a ValueError names the valid paths)."""
    try:
        node = _walk(model, path)
    except (AttributeError, KeyError, TypeError):
        node = None
    if not eqx.is_array(node):
        raise ValueError(
            f"{path!r} is not a parameter of this model; its parameters are "
            f"{', '.join(parameter_paths(model))}."
        )
    return node


def with_parameters(model: eqx.Module, values: Mapping[str, ArrayLike]) -> eqx.Module:
    """A copy of `model` with the parameters at the given paths replaced (as float arrays).

    No validation happens here, so that it works under jit and vmap; see `check_parameters`.
    """
    if not values:
        return model
    paths = tuple(values)
    for path in paths:
        get_parameter(model, path)
    new = [jnp.asarray(values[path], dtype=float) for path in paths]
    return eqx.tree_at(lambda m: [_walk(m, path) for path in paths], model, new)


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

"""The command's saved files: `simulate --model FILE` reads a model or a fit, `fit --save FILE`
writes one (`sj.save` / `sj.load`)."""

import argparse
import math
import pathlib

from .config import ConfigError


def saved_model(args):
    """The model (and y0) of `--model FILE`: a saved model, or a saved fit's model and y0."""
    import numpy as np

    from .._fit.result import FitResult
    from .._models.abstract import AbstractModel
    from .._persist.archive import load

    try:
        saved = load(args.model)
    except (ValueError, OSError) as error:
        raise ConfigError(f"--model {args.model}: {str(error).splitlines()[0]}") from None
    if isinstance(saved, FitResult):
        model, y0 = saved.model, saved.y0
    elif isinstance(saved, AbstractModel):
        model, y0 = saved, None
    else:
        raise ConfigError(f"--model {args.model}: holds a {type(saved).__name__}, not a model")
    y0 = y0 if args.y0 is None else args.y0
    if y0 is None or args.t1 is None:
        raise ConfigError(f"--model {args.model}: give --t1 and, for a saved model, --y0")
    if np.shape(y0) != (len(model.state_names),):
        names = ",".join(model.state_names)
        raise ConfigError(f"--y0: the model's state is ({names}), got {len(y0)} values")
    return str(args.model), model, np.asarray(y0, dtype=float), {}


def check_save(path: str) -> pathlib.Path:
    """The resolved path of `--save`, or a ConfigError."""
    resolved = pathlib.Path(path).expanduser().resolve()
    if not resolved.parent.is_dir() or resolved.is_dir():
        raise ConfigError(f"--save {path}: needs a file in an existing folder")
    return resolved


def numbers(text: str) -> list[float]:
    """`--y0 1,0,0,1.2`: finite numbers separated by commas."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if not values or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(
            f"must be finite numbers separated by commas, got {text!r}"
        )
    return values

"""`save` and `load`: a model, a `FitResult` or a `SweepConfig` as one file of data.

The file is a zip of `spherejax.json` (the structure: format and library versions, the object's
tree from `codec`, the SHA-256 of every array and a checksum of the whole) and one `.npy` per
array under `arrays/`, read with `allow_pickle=False`. Nothing in it is code: classes come from
the library's registry, functions are passed back by the caller and checked against their
fingerprints. A file from a newer format, with an unknown class, a missing or extra member, an
edit that breaks a checksum, or a pickle, is refused as a whole before anything is built.
"""

import hashlib
import io
import json
import os
import pathlib
import tempfile
import zipfile
from collections.abc import Callable, Mapping
from importlib import metadata

import numpy as np

from .codec import Decoder, Encoder, fingerprint, function_paths

FORMAT = "spherejax"
FORMAT_VERSION = 1
"""Bumped when the layout changes; a file of a newer version is refused."""
STRUCTURE = "spherejax.json"


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _checksum(body: dict) -> str:
    return _digest(json.dumps(body, sort_keys=True, separators=(",", ":")).encode())


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def save(obj, path: str | os.PathLike, *, functions: str = "refuse") -> pathlib.Path:
    """Write a model, a `fit.FitResult` or an `sj.SweepConfig` to `path` as data.

    **Arguments:** `obj`; `path` (conventionally `.sjz`); `functions`: "refuse" (default: an
    object holding a user function, such as a `FunctionSurface`'s or a `HeightField`'s `fn` or
    a sweep's event, raises ValueError naming it) or "by_name" (record each function's path,
    e.g. "surface.fn", and its fingerprint; `load` then needs the functions back).

    **Returns:** the path written (atomically: a failed save leaves no file).
    """
    if functions not in ("refuse", "by_name"):
        raise ValueError(f'functions must be "refuse" or "by_name", got {functions!r}.')
    encoder = Encoder(functions)
    root = encoder.encode(obj)
    if not (isinstance(root, dict) and "class" in root):
        raise ValueError(f"sj.save writes a model, a FitResult or a SweepConfig, got {obj!r:.60}.")
    blobs = {key: _npy(array) for key, array in encoder.arrays.items()}
    body = {
        "format": FORMAT, "format_version": FORMAT_VERSION,
        "library_version": metadata.version("spherejax"), "root": root,
        "functions": encoder.records, "arrays": {k: _digest(b) for k, b in blobs.items()},
    }  # fmt: skip
    body["checksum"] = _checksum(body)
    path = pathlib.Path(path)
    handle, temporary = tempfile.mkstemp(dir=path.parent or ".", prefix=f".{path.name}.")
    try:
        with os.fdopen(handle, "wb") as file, zipfile.ZipFile(file, "w") as archive:
            archive.writestr(STRUCTURE, json.dumps(body, indent=1))
            for key, blob in blobs.items():
                archive.writestr(f"arrays/{key}.npy", blob)
        os.replace(temporary, path)
    except BaseException:
        pathlib.Path(temporary).unlink(missing_ok=True)
        raise
    return path


def _refuse(path, why: str) -> ValueError:
    return ValueError(f"{path}: not loaded: {why}.")


def _read(path) -> tuple[dict, dict]:
    """The checked structure and arrays of a file, or ValueError."""
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            if STRUCTURE not in names:
                raise _refuse(path, f"it has no {STRUCTURE} (not a file sj.save wrote)")
            body = json.loads(archive.read(STRUCTURE))
            if not isinstance(body, dict) or body.get("format") != FORMAT:
                raise _refuse(path, "it is not a spherejax file")
            version = body.get("format_version")
            if not isinstance(version, int) or version > FORMAT_VERSION:
                raise _refuse(
                    path, f"it was written in format version {version!r}, newer than this "
                    f"spherejax's {FORMAT_VERSION} (by spherejax {body.get('library_version')}); "
                    "upgrade spherejax",
                )  # fmt: skip
            claimed = body.pop("checksum", None)
            if claimed != _checksum(body):
                raise _refuse(path, f"the checksum of its {STRUCTURE} does not match (edited?)")
            expected = {f"arrays/{key}.npy" for key in body["arrays"]}
            extra = sorted(names - expected - {STRUCTURE})
            if extra or expected - names:
                missing = sorted(expected - names)
                raise _refuse(path, f"unexpected members {extra} or missing ones {missing}")
            blobs = {key: archive.read(f"arrays/{key}.npy") for key in body["arrays"]}
    except (zipfile.BadZipFile, EOFError, OSError, KeyError, json.JSONDecodeError) as error:
        raise _refuse(path, f"it is truncated or not a spherejax file ({error})") from None
    arrays = {}
    for key, blob in blobs.items():
        if _digest(blob) != body["arrays"][key]:
            raise _refuse(path, f"the array {key} does not match its checksum (edited?)")
        try:
            arrays[key] = np.load(io.BytesIO(blob), allow_pickle=False)
        except ValueError as error:
            raise _refuse(
                path, f"the array {key} carries a pickle or is malformed ({error})"
            ) from None
    return body, arrays


def load(path: str | os.PathLike, *, functions: Mapping[str, Callable] | None = None):
    """Read back what `save` wrote, bit for bit.

    **Arguments:** `path`; `functions`: {path in the object: function} for a file saved with
    `functions="by_name"` (e.g. {"surface.fn": fn}); each is checked against its fingerprint.

    **Returns:** the model, `FitResult` or `SweepConfig`.

    **Raises:** ValueError for a file of a newer format, a truncated or edited one, one naming a
    class the library does not know, one carrying a pickle, or missing or mismatched functions.
    """
    body, arrays = _read(path)
    given = dict(functions or {})
    recorded = function_paths(body["root"])
    if recorded != body["functions"]:
        raise _refuse(path, "its function records are inconsistent")
    missing, extra = sorted(set(recorded) - set(given)), sorted(set(given) - set(recorded))
    if missing:
        hint = ", ".join(f"{p!r}: ..." for p in missing)
        raise _refuse(path, f"it needs its functions back: sj.load(path, functions={{{hint}}})")
    if extra:
        raise _refuse(path, f"it holds no function at {extra} (it records {sorted(recorded)})")
    for name, fn in given.items():
        if fingerprint(fn, name) != recorded[name]:
            raise _refuse(path, f"the function given for {name} is not the one saved")
    root = body["root"]
    if not (isinstance(root, dict) and "class" in root):
        raise _refuse(path, "it holds no model, FitResult or SweepConfig")
    try:
        return Decoder(arrays, given).decode(root)
    except ValueError as error:  # an unknown class, or a value its constructor refuses
        raise _refuse(path, str(error).rstrip(".")) from None
    except (KeyError, TypeError, AttributeError, IndexError) as error:
        why = f"its structure is malformed ({type(error).__name__}: {error})"
        raise _refuse(path, why) from None

"""Artifacts to files and back: JSON for structure, one .npy file per array. No pickles.

A value is encoded recursively: artifacts become `{"__artifact__": name, "fields": {...}}`, arrays
become `{"__array__": key}` naming `arrays/<key>.npy`, dicts become `{"__dict__": {...}}`, lists
stay lists, scalars and strings stay themselves. Plain .npy files rather than one .npz: loading
skips the zip CRC pass, which made a 640x480 RGB-D cache hit 4-5x slower (measured here).
"""

from __future__ import annotations

import dataclasses
import json
import os
from typing import Any

import numpy as np

from engine.artifacts import ARTIFACT_TYPES
from engine.errors import InputError

STRUCTURE = "artifact.json"
ARRAYS = "arrays"


def encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        name = type(value).__name__
        if ARTIFACT_TYPES.get(name) is not type(value):
            raise TypeError(f"{name} is not a registered @artifact; decorate it to store it")
        return {"__artifact__": name,
                "fields": {f.name: encode(getattr(value, f.name), arrays)
                           for f in dataclasses.fields(value)}}
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            raise TypeError("object arrays cannot be stored; use a list of arrays")
        key = f"a{len(arrays)}"
        arrays[key] = value
        return {"__array__": key}
    if isinstance(value, (list, tuple)):
        return [encode(v, arrays) for v in value]
    if isinstance(value, dict):
        return {"__dict__": {str(k): encode(v, arrays) for k, v in value.items()}}
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot store a {type(value).__name__}; artifacts hold arrays, scalars, "
                    "strings, lists, dicts and other artifacts")


def decode(node: Any, arrays) -> Any:
    if isinstance(node, list):
        return [decode(v, arrays) for v in node]
    if isinstance(node, dict):
        if "__array__" in node:
            return arrays[node["__array__"]]
        if "__dict__" in node:
            return {k: decode(v, arrays) for k, v in node["__dict__"].items()}
        name = node["__artifact__"]
        cls = ARTIFACT_TYPES.get(name)
        if cls is None:
            raise InputError(f"stored artifact type '{name}' is not known here; "
                             "install the plugin package that defines it")
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: decode(v, arrays) for k, v in node["fields"].items() if k in names})
    return node


class _LazyArrays:
    """Loads each referenced .npy file when the structure asks for it."""

    def __init__(self, folder: str):
        self.folder = folder

    def __getitem__(self, key: str) -> np.ndarray:
        try:
            return np.load(os.path.join(self.folder, key + ".npy"), allow_pickle=False)
        except (OSError, ValueError) as err:
            raise InputError(f"cannot read array {key} in {self.folder}: {err}",
                             hint="delete that cache entry or run with cache=refresh") from err


def save(value: Any, directory: str) -> None:
    """Write `value` into an existing, empty directory."""
    arrays: dict[str, np.ndarray] = {}
    structure = encode(value, arrays)
    if arrays:
        os.makedirs(os.path.join(directory, ARRAYS))
        for key, array in arrays.items():
            np.save(os.path.join(directory, ARRAYS, key + ".npy"), array, allow_pickle=False)
    with open(os.path.join(directory, STRUCTURE), "w") as f:
        json.dump(structure, f)


def load(directory: str) -> Any:
    try:
        with open(os.path.join(directory, STRUCTURE)) as f:
            structure = json.load(f)
        folder = os.path.join(directory, ARRAYS)
        arrays = _LazyArrays(folder)
    except (OSError, ValueError, KeyError) as err:
        raise InputError(f"cannot read stored artifact in {directory}: {err}",
                         hint="delete that folder or run with cache=refresh") from err
    return decode(structure, arrays)

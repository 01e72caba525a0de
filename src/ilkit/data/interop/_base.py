"""What the robomimic and Minari converters share: episode metadata as key-value attributes, dtype mapping
of foreign arrays, per-array checks, and writing a new ilkit dataset all at once (or not at all).

Episode metadata travels as plain attributes (an HDF5 demo's or a Minari episode's)::

    source, interface      strings from schema.SOURCES / schema.INTERFACES
    success                bool, absent when unknown
    seed                   int, absent when unknown (Minari keeps it in its own ``seed`` field)
    tags                   the tags object as a JSON string

A file without them (one robomimic or Minari wrote itself) gets source and interface ``logged``.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

from ilkit.data.dataset import Dataset
from ilkit.data.schema import INTERFACES, SOURCES, DatasetInfo, EpisodeMeta
from ilkit.errors import IlkitError

META_KEYS = ("source", "interface", "success", "seed", "tags")


@dataclass
class Report:
    """What an export or import did: where, how many episodes and steps, and notes a user should read
    (what had no place in the other format)."""

    path: str
    episodes: int
    steps: int
    notes: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {"path": self.path, "episodes": self.episodes, "steps": self.steps, "notes": list(self.notes)}


def meta_attrs(meta: EpisodeMeta) -> dict[str, Any]:
    """An episode's source, interface, success, seed and tags as attributes (None values left out)."""
    out: dict[str, Any] = {"source": meta.source, "interface": meta.interface,
                           "tags": json.dumps(meta.tags, sort_keys=True, default=_json_default)}
    if meta.success is not None:
        out["success"] = bool(meta.success)
    if meta.seed is not None:
        out["seed"] = int(meta.seed)
    return out


def meta_from_attrs(attrs: Mapping[str, Any], where: str) -> dict[str, Any]:
    """``add_episode`` keyword arguments (source, interface, success, seed, tags) from attributes written
    by ``meta_attrs``; a missing source or interface is ``logged``. A one-line error names ``where``."""
    source = _text(attrs.get("source", "logged"))
    interface = _text(attrs.get("interface", "logged"))
    if source not in SOURCES:
        raise IlkitError(f"{where}: source {source!r} is not one of {', '.join(SOURCES)}")
    if interface not in INTERFACES:
        raise IlkitError(f"{where}: interface {interface!r} is not one of {', '.join(INTERFACES)}")
    success = attrs.get("success")
    if success is not None and not isinstance(success, (bool, np.bool_)):
        raise IlkitError(f"{where}: success {success!r} is not true or false")
    seed = attrs.get("seed")
    if seed is not None and (not isinstance(seed, (int, np.integer)) or isinstance(seed, (bool, np.bool_))):
        raise IlkitError(f"{where}: seed {seed!r} is not an integer")
    tags: Any = {}
    if "tags" in attrs:
        try:
            tags = json.loads(_text(attrs["tags"]))
        except (json.JSONDecodeError, TypeError) as e:
            raise IlkitError(f"{where}: tags is not a JSON object ({e})") from None
        if not isinstance(tags, dict):
            raise IlkitError(f"{where}: tags is not a JSON object, got {type(tags).__name__}")
    return {"source": source, "interface": interface, "success": None if success is None else bool(success),
            "seed": None if seed is None else int(seed), "tags": tags}


def plain(value: Any) -> Any:
    """An attribute value as JSON data (numpy scalars and arrays as Python values, bytes as text)."""
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()] if value.dtype.kind in "SO" else value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _text(value: Any) -> Any:
    return value.decode("utf-8") if isinstance(value, bytes) else value.item() if isinstance(value, np.generic) else value


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.generic, np.ndarray)):
        return o.tolist()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


# ---- foreign arrays ----------------------------------------------------------------------------------
_DTYPE_MAP = {"float16": "float32", "float32": "float32", "float64": "float64", "int8": "int32", "int16": "int32",
              "int32": "int32", "int64": "int64", "uint8": "uint8", "uint16": "int32", "uint32": "int64", "bool": "bool"}
"""A foreign array's dtype -> the ilkit feature dtype that holds every one of its values exactly."""


def ilkit_dtype(dtype: np.dtype, where: str, name: str) -> str:
    """The ilkit dtype for a foreign array's dtype; a one-line error for any other (strings, objects, complex...)."""
    mapped = _DTYPE_MAP.get(np.dtype(dtype).name)
    if mapped is None:
        raise IlkitError(f"{where}: {name} has dtype {np.dtype(dtype)}, which ilkit cannot store "
                         f"(use one of {', '.join(sorted(_DTYPE_MAP))})")
    return mapped


def check_steps(arr: np.ndarray, where: str, name: str, length: int, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``arr`` checked to hold ``length`` steps (of ``shape`` when given) and, if float, only finite values."""
    arr = np.asarray(arr)
    ilkit_dtype(arr.dtype, where, name)
    if arr.ndim == 0 or len(arr) != length:
        raise IlkitError(f"{where}: {name} has {len(arr) if arr.ndim else 0} steps, expected {length}")
    if shape is not None and arr.shape[1:] != shape:
        raise IlkitError(f"{where}: {name} has shape {arr.shape[1:]} a step, expected {shape}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr.reshape(length, -1)))[0, 0])
        raise IlkitError(f"{where}: {name} has NaN or inf at step {bad}")
    return arr


def exact_cast(arr: np.ndarray, dtype: str, where: str, name: str) -> np.ndarray:
    """``arr`` in ``dtype``, or a one-line error if that would change a value."""
    if arr.dtype == np.dtype(dtype):
        return arr
    cast = arr.astype(dtype)
    if not np.array_equal(cast, arr):
        raise IlkitError(f"{where}: {name} has dtype {arr.dtype}, and its values change when stored as {dtype}")
    return cast


def concat_dtype(dtypes: list[str]) -> str:
    """The dtype of several keys concatenated into one state: theirs if they agree, else float64."""
    return dtypes[0] if len(set(dtypes)) == 1 else "float64"


# ---- writing ------------------------------------------------------------------------------------------
def check_new_output(out: Path) -> None:
    """``out`` may be written: it does not exist, or is an empty directory."""
    if out.exists() and not (out.is_dir() and not any(out.iterdir())):
        raise IlkitError(f"{out} already exists (choose another --out or remove it)")


def write_dataset(out: Path, info: DatasetInfo, episodes: Iterable[dict[str, Any]]) -> Dataset:
    """Creates the dataset ``out`` from ``episodes`` (``Dataset.add_episode`` keyword arguments each) in a
    hidden sibling directory and renames it into place when every episode is in, so a failure leaves no
    half-written dataset behind."""
    check_new_output(out)
    tmp = out.parent / f".{out.name}.import-tmp"
    if tmp.exists():
        shutil.rmtree(tmp)  # (a previous import that was killed)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        ds = Dataset.create(tmp, info)
        for ep in episodes:
            ds.add_episode(**ep)
        if out.is_dir():
            out.rmdir()
        os.rename(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return Dataset(out)

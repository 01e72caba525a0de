"""How one episode's arrays become parquet columns and back: validation against the feature schema, the
column encodings (a fixed-size list of numbers; a ``zstd`` feature's one fixed-size binary value a step)
and the writer's per-column compression. ``ilkit.data.dataset`` (appends, reads) and ``ilkit.data.edit``
(rewrites) share them."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ilkit.data.schema import Feature
from ilkit.errors import IlkitError


def check_array(name: str, where: str, arr: np.ndarray, feat: Feature, length: int) -> np.ndarray:
    """Validates one per-step array against its feature and returns it in the schema's dtype."""
    arr = np.asarray(arr)
    if arr.ndim == len(feat.shape) and feat.shape == (1,) and arr.shape == (length,):
        arr = arr.reshape(length, 1)
    if arr.shape != (length, *feat.shape):
        raise IlkitError(f"{where}: {name} has shape {arr.shape} but the dataset declares {(length, *feat.shape)}")
    kind = np.dtype(feat.dtype).kind
    if arr.dtype.kind != kind and not (kind in "iu" and arr.dtype.kind in "iu"):
        raise IlkitError(f"{where}: {name} has dtype {arr.dtype} but the dataset declares {feat.dtype}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr.reshape(length, -1)))[0, 0])
        raise IlkitError(f"{where}: {name} has NaN or inf at step {bad}")
    if feat.choices is not None:
        lo, hi = int(arr.min()), int(arr.max())
        if lo < 0 or hi >= feat.choices:
            raise IlkitError(f"{where}: {name} has value {lo if lo < 0 else hi} outside 0..{feat.choices - 1}")
    return arr.astype(feat.dtype, copy=False)


def to_column(arr: np.ndarray, feat: Feature) -> pa.Array:
    if feat.codec == "zstd":  # one fixed-size binary value per step: its C-order bytes
        flat = np.ascontiguousarray(arr).reshape(len(arr), -1)
        return pa.FixedSizeBinaryArray.from_buffers(pa.binary(flat.shape[1]), len(flat), [None, pa.py_buffer(flat)])
    flat = arr.reshape(len(arr), -1)
    values = pa.array(flat.reshape(-1), type=pa.from_numpy_dtype(np.dtype(feat.dtype)))
    return pa.FixedSizeListArray.from_arrays(values, flat.shape[1])


def from_column(col: pa.ChunkedArray, feat: Feature) -> np.ndarray:
    """The column as (T, *shape), decoded by its stored type (so a file reads whatever codec wrote it)."""
    col = col.combine_chunks()
    if pa.types.is_fixed_size_binary(col.type):
        if col.null_count or col.type.byte_width != feat.size:
            raise ValueError(f"{col.null_count} nulls, {col.type.byte_width} bytes a step, {feat.size} declared")
        values = np.frombuffer(col.buffers()[1], np.uint8, count=len(col) * feat.size, offset=col.offset * feat.size)
        return values.reshape(len(col), *feat.shape)
    if not (pa.types.is_fixed_size_list(col.type) or pa.types.is_list(col.type) or pa.types.is_large_list(col.type)):
        raise ValueError(f"stored as {col.type}, not a list of values a step")
    if col.null_count or col.values.null_count:
        raise ValueError("it has null values")
    if not pa.types.is_fixed_size_list(col.type) and any(n != feat.size for n in col.value_lengths().to_numpy(zero_copy_only=False)):
        raise ValueError(f"its steps do not all hold {feat.size} values")
    values = col.flatten().to_numpy(zero_copy_only=False)
    return values.reshape(len(col), *feat.shape)  # stored dtype kept: check_array compares it with the declared one


_ZSTD_LEVEL = 3
"""zstd level for ``zstd`` columns: on PushT frames level 3 is 15% smaller than 1 and reads as fast."""


FEATURES_KEY = b"ilkit.features"
"""Schema metadata key of an episode file: the features (dtype, shape, choices; not the codec) it was written
for, as JSON, so a reader can tell when meta/info.json no longer describes the file."""


def layout_json(features: dict[str, Feature]) -> bytes:
    """The features' dtypes, shapes and choices as canonical JSON (what ``FEATURES_KEY`` holds)."""
    return json.dumps({k: {**f.to_json(), "codec": None} for k, f in sorted(features.items())}, sort_keys=True).encode()


def write_episode_table(table: pa.Table, where: Any, features: dict[str, Feature]) -> None:
    """Writes one episode's table to ``where`` (a path or file): columns of a ``zstd`` feature zstd-compressed
    without a dictionary or statistics, every other column as parquet's defaults (snappy, dictionary) would;
    the features it holds are recorded under ``FEATURES_KEY``."""
    held = {k: f for k, f in features.items() if k in table.column_names}
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), FEATURES_KEY: layout_json(held)})
    coded = {k for k, f in features.items() if f.codec == "zstd" and k in table.column_names}
    if not coded:
        pq.write_table(table, where)
        return
    # per-column settings are keyed by parquet leaf path: a list column's values live at NAME.list.element
    leaves = {name: name if name in coded or not pa.types.is_list(t) and not pa.types.is_fixed_size_list(t)
              else f"{name}.list.element" for name, t in zip(table.column_names, table.schema.types)}
    pq.write_table(table, where, compression={leaf: "zstd" if name in coded else "snappy" for name, leaf in leaves.items()},
                   compression_level={leaves[name]: _ZSTD_LEVEL for name in coded},
                   use_dictionary=[leaf for name, leaf in leaves.items() if name not in coded],
                   write_statistics=[leaf for name, leaf in leaves.items() if name not in coded])  # (min/max frames: waste)

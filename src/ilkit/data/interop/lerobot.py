"""LeRobot datasets in and out: ``export_lerobot`` writes an ilkit dataset in LeRobot's v2.1 or v3.0
layout, ``import_lerobot`` reads either layout (and v2.0) into a new ilkit dataset.

What goes where (ilkit -> LeRobot; the import reverses it exactly)::

    ilkit                        LeRobot feature (one parquet column a frame)
    observation.state, action    same names, same dtype; a shape (1,) feature is a scalar column
    observation.image(s.<cam>)   dtype "image": one PNG a frame in the parquet (HF Image struct {bytes, path})
    other features               same names (1-D arrays)
    reward                       next.reward      float32
    terminated or truncated      next.done        bool (LeRobot's meaning: the episode ended at this frame)
    terminated, truncated        next.terminated, next.truncated  bool (so both come back exactly)
    step and episode             timestamp, frame_index, episode_index, index, task_index
    env id                       the one task (every frame's task_index is 0)
    info.json: env id, options,  "ilkit" key of meta/info.json (LeRobot ignores keys it does not know)
      each feature's dtype, shape, choices, codec
    each episode's source,       "ilkit" key of its meta/episodes.jsonl line (v2.1), "ilkit" column of
      interface, success, seed,    meta/episodes/*/*.parquet (v3.0, a JSON string)
      tags

Layouts (LeRobot's own, field for field)::

    v2.1 (LeRobot <= 0.3)  meta/info.json, meta/episodes.jsonl, meta/tasks.jsonl, meta/episodes_stats.jsonl,
                           data/chunk-CCC/episode_EEEEEE.parquet (one file an episode, 1000 episodes a chunk)
    v3.0 (LeRobot >= 0.4)  meta/info.json, meta/tasks.parquet, meta/stats.json,
                           meta/episodes/chunk-000/file-000.parquet (one row an episode: tasks, length, its data
                           file, dataset_from_index/dataset_to_index, stats/<feature>/<min|max|mean|std|count>),
                           data/chunk-CCC/file-FFF.parquet (many episodes a file, a new file past 100 MB)

Statistics are exact (every frame, images per channel scaled to [0, 1]); v3.0's quantiles are left out
(LeRobot's default normalizations use mean/std and min/max). Images go out as PNGs, never videos.

Both directions build the result in a hidden folder beside ``out`` and rename it into place when it is
complete, so a failure leaves no ``out``. The import checks every metadata file, every path and every data
file's columns and row count before it writes anything (``ilkit.data.interop.lerobot_read``).
"""

from __future__ import annotations

import io
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ilkit.data.dataset import Dataset, Episode
from ilkit.data.schema import ACTION, OBS, DatasetInfo, is_image
from ilkit.errors import IlkitError

VERSIONS = ("v2.1", "v3.0")
CHUNK_SIZE = 1000
"""Episodes a chunk folder holds (v2.1), files a chunk folder holds (v3.0): LeRobot's default."""
DATA_FILE_MB = 100
"""v3.0 starts a new data file once the current one holds this many MB (uncompressed): LeRobot's default."""

REWARD, DONE, TERMINATED, TRUNCATED = "next.reward", "next.done", "next.terminated", "next.truncated"
INDEX_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
"""The columns every LeRobot frame has."""
RESERVED = (REWARD, DONE, TERMINATED, TRUNCATED, *INDEX_COLUMNS, "task")
"""Names LeRobot gives its own columns (and ``task``, the string each loaded frame carries)."""
_SCALAR = {"dtype": None, "shape": [1], "names": None}
_IMAGE_NAMES = ["height", "width", "channels"]


@dataclass
class LeRobotReport:
    """What an export or import wrote: the folder, the LeRobot version, episodes and frames."""

    path: str
    version: str
    episodes: int
    frames: int

    def to_json(self) -> dict[str, Any]:
        return {"path": self.path, "version": self.version, "episodes": self.episodes, "frames": self.frames}


# ---- export -----------------------------------------------------------------------------------------------
def export_lerobot(dataset: str | Path, out: str | Path, *, version: str = "v3.0") -> LeRobotReport:
    """Writes the ilkit dataset ``dataset`` as a LeRobot dataset folder ``out`` (which must not exist, or be
    empty) in layout ``version`` (v2.1 or v3.0). Errors: a one-line ``IlkitError`` for a bad version, an empty
    dataset, or a feature LeRobot has no place for (a non-image feature of more than one dimension, an image
    that is not (H, W, 3) uint8, a name LeRobot reserves)."""
    version = normalize_version(version)
    ds = Dataset(dataset)
    if not len(ds):
        raise IlkitError(f"dataset {ds.root}: no episodes to export")
    features = lerobot_features(ds.info, where=f"dataset {ds.root}")
    out = Path(out)
    writer_cls = _V21Writer if version == "v2.1" else _V30Writer
    with _staging(out) as tmp:
        writer = writer_cls(tmp, features)
        index = 0
        for ep in ds.iter_episodes():
            values = _frame_values(ep, ds.info, index)
            line = {"source": ep.meta.source, "interface": ep.meta.interface, "success": ep.meta.success,
                    "seed": ep.meta.seed, "tags": ep.meta.tags}
            writer.add(ep.meta.index, _table(values, features), _episode_stats(values, features), [ds.info.env_id], line)
            index += len(ep)
        info = {"codebase_version": version, "robot_type": None, "total_episodes": len(ds), "total_frames": index,
                "total_tasks": 1, **writer.layout(), "fps": _fps_out(ds.info.fps), "splits": {"train": f"0:{len(ds)}"},
                "data_path": writer.data_path, "video_path": None, "features": features,
                "ilkit": {"format_version": ds.info.format_version, "env_id": ds.info.env_id, "extra": ds.info.extra,
                          "features": {k: f.to_json() for k, f in ds.info.features.items()}}}
        writer.finish([ds.info.env_id])
        _write_json(tmp / "meta" / "info.json", info)
    return LeRobotReport(str(out), version, len(ds), index)


def normalize_version(version: str) -> str:
    """'v2.1', '2.1', 'v3.0', '3.0', '3' -> the layout's name; a one-line error otherwise."""
    v = version.strip().lower().lstrip("v")
    v = {"2.1": "v2.1", "3": "v3.0", "3.0": "v3.0"}.get(v, "")
    if not v:
        raise IlkitError(f"--version {version!r}: use v2.1 (LeRobot <= 0.3) or v3.0 (LeRobot >= 0.4)")
    return v


def lerobot_features(info: DatasetInfo, where: str) -> dict[str, dict[str, Any]]:
    """LeRobot's ``features`` for ``info``, in column order: ilkit's features, then next.*, then the indices."""
    out: dict[str, dict[str, Any]] = {}
    for name, feat in info.features.items():
        if name in RESERVED or "/" in name:
            raise IlkitError(f"{where}: feature {name!r} has a name LeRobot reserves or cannot hold ('/'); rename it")
        if is_image(name):
            if feat.dtype != "uint8" or len(feat.shape) != 3 or feat.shape[2] != 3:
                raise IlkitError(f"{where}: image feature {name!r} is {feat.dtype} {feat.shape}; LeRobot images are "
                                 "uint8 (H, W, 3)")
            out[name] = {"dtype": "image", "shape": list(feat.shape), "names": _IMAGE_NAMES}
        elif len(feat.shape) != 1:
            raise IlkitError(f"{where}: feature {name!r} has shape {feat.shape}; LeRobot export takes 1-D features "
                             "(and (H, W, 3) images)")
        else:
            out[name] = {"dtype": feat.dtype, "shape": list(feat.shape), "names": None}
    for name, dtype in ((REWARD, "float32"), (DONE, "bool"), (TERMINATED, "bool"), (TRUNCATED, "bool"),
                        ("timestamp", "float32"), *((k, "int64") for k in INDEX_COLUMNS[1:])):
        out[name] = {**_SCALAR, "dtype": dtype}
    return out


def _frame_values(ep: Episode, info: DatasetInfo, start: int) -> dict[str, np.ndarray]:
    """Episode ``ep``'s arrays under LeRobot's names (its first frame has global ``index`` ``start``)."""
    T = len(ep)
    frames = np.arange(T, dtype=np.int64)
    values: dict[str, np.ndarray] = {OBS: ep.obs, ACTION: ep.action, **ep.extra, REWARD: ep.reward.astype(np.float32),
                                     DONE: ep.terminated | ep.truncated, TERMINATED: ep.terminated,
                                     TRUNCATED: ep.truncated, "timestamp": (frames / info.fps).astype(np.float32),
                                     "frame_index": frames, "episode_index": np.full(T, ep.meta.index, np.int64),
                                     "index": start + frames, "task_index": np.zeros(T, np.int64)}
    return values


def _table(values: dict[str, np.ndarray], features: dict[str, dict[str, Any]]) -> pa.Table:
    """The frames as one parquet table, columns in ``features`` order."""
    return pa.table({name: _png_column(values[name]) if spec["dtype"] == "image" else _value_column(values[name], spec)
                     for name, spec in features.items()})


def _value_column(arr: np.ndarray, spec: dict[str, Any]) -> pa.Array:
    arr = np.ascontiguousarray(arr, dtype=spec["dtype"])
    if spec["shape"] == [1]:  # LeRobot (HF Value): a scalar a frame
        return pa.array(arr.reshape(-1))
    return pa.FixedSizeListArray.from_arrays(pa.array(arr.reshape(-1)), spec["shape"][0])


def _png_column(frames: np.ndarray) -> pa.Array:
    """(T, H, W, 3) uint8 -> the HF Image struct LeRobot reads: {bytes: PNG, path: null} a frame."""
    from PIL import Image

    pngs = []
    for frame in frames:
        buf = io.BytesIO()
        Image.fromarray(frame).save(buf, format="PNG", compress_level=1)
        pngs.append(buf.getvalue())
    return pa.StructArray.from_arrays([pa.array(pngs, pa.binary()), pa.nulls(len(pngs), pa.string())], ["bytes", "path"])


# ---- statistics ---------------------------------------------------------------------------------------------
Stats = dict[str, dict[str, np.ndarray]]


def _episode_stats(values: dict[str, np.ndarray], features: dict[str, dict[str, Any]]) -> Stats:
    """LeRobot's per-episode stats of every column: min, max, mean, std over frames ((D,) arrays; images
    per channel scaled to [0, 1], (3, 1, 1)) and count (1,)."""
    out: Stats = {}
    for name, spec in features.items():
        arr = values[name]
        if spec["dtype"] == "image":
            out[name] = {k: v.reshape(-1, 1, 1) / 255.0 for k, v in _pixel_stats(arr).items()}
        else:
            x = arr.reshape(len(arr), -1)
            out[name] = {"min": x.min(0), "max": x.max(0), "mean": x.mean(0, dtype=np.float64), "std": x.std(0, dtype=np.float64)}
        out[name]["count"] = np.array([len(arr)])
    return out


def _pixel_stats(frames: np.ndarray) -> dict[str, np.ndarray]:
    """Per-channel min, max, mean, std of (T, H, W, C) uint8 frames, exact, from each channel's histogram of
    the 256 values (one pass over the pixels, no float copy of them)."""
    rows = np.moveaxis(frames, -1, 0).reshape(frames.shape[-1], -1)
    hist = np.stack([np.bincount(r, minlength=256) for r in rows]).astype(np.float64)  # (C, 256)
    v = np.arange(256, dtype=np.float64)
    n = hist.sum(1)
    mean = hist @ v / n
    var = hist @ (v * v) / n - mean**2
    seen = hist > 0
    return {"min": seen.argmax(1), "max": 255 - seen[:, ::-1].argmax(1), "mean": mean, "std": np.sqrt(np.maximum(var, 0))}


def aggregate_stats(per_episode: list[Stats]) -> Stats:
    """Whole-dataset stats from per-episode ones: min of mins, max of maxes, count-weighted mean, pooled std."""
    out: Stats = {}
    for name in per_episode[0]:
        s = [st[name] for st in per_episode]
        counts = np.array([x["count"][0] for x in s], dtype=np.float64)
        means = np.stack([x["mean"] for x in s]).astype(np.float64)
        w = counts.reshape(-1, *[1] * (means.ndim - 1))
        mean = (means * w).sum(0) / counts.sum()
        var = ((np.stack([x["std"] for x in s]) ** 2 + (means - mean) ** 2) * w).sum(0) / counts.sum()
        out[name] = {"min": np.min(np.stack([x["min"] for x in s]), 0), "max": np.max(np.stack([x["max"] for x in s]), 0),
                     "mean": mean, "std": np.sqrt(var), "count": np.array([int(counts.sum())])}
    return out


def _stats_json(stats: Stats) -> dict[str, dict[str, Any]]:
    return {name: {k: v.tolist() for k, v in s.items()} for name, s in stats.items()}


# ---- the two layouts ----------------------------------------------------------------------------------------
def _hf_features(features: dict[str, dict[str, Any]], list_type: str) -> bytes:
    """The ``huggingface`` parquet metadata that makes HF ``datasets`` (and so LeRobot) read image columns as
    images: ``Features.to_dict()`` of LeRobot's mapping (``list_type``: "Sequence" for datasets 3, "List" for 4)."""
    def one(spec: dict[str, Any]) -> dict[str, Any]:
        if spec["dtype"] == "image":
            return {"_type": "Image"}
        value = {"dtype": spec["dtype"], "_type": "Value"}
        return value if spec["shape"] == [1] else {"feature": value, "length": spec["shape"][0], "_type": list_type}

    return json.dumps({"info": {"features": {k: one(s) for k, s in features.items()}}}).encode()


def _with_metadata(table: pa.Table, hf: bytes) -> pa.Table:
    return table.replace_schema_metadata({b"huggingface": hf})


class _V21Writer:
    """One parquet file an episode; episodes, tasks and stats as JSON lines."""

    data_path = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"

    def __init__(self, root: Path, features: dict[str, dict[str, Any]]) -> None:
        self.root, self.hf = root, _hf_features(features, "Sequence")
        self.episodes: list[dict[str, Any]] = []
        self.stats: list[dict[str, Any]] = []

    def add(self, index: int, table: pa.Table, stats: Stats, tasks: list[str], ilkit: dict[str, Any]) -> None:
        path = self.root / self.data_path.format(episode_chunk=index // CHUNK_SIZE, episode_index=index)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(_with_metadata(table, self.hf), path)
        self.episodes.append({"episode_index": index, "tasks": tasks, "length": table.num_rows, "ilkit": ilkit})
        self.stats.append({"episode_index": index, "stats": _stats_json(stats)})

    def layout(self) -> dict[str, Any]:
        return {"total_videos": 0, "total_chunks": -(-len(self.episodes) // CHUNK_SIZE), "chunks_size": CHUNK_SIZE}

    def finish(self, tasks: list[str]) -> None:
        meta = self.root / "meta"
        _write_lines(meta / "episodes.jsonl", self.episodes)
        _write_lines(meta / "episodes_stats.jsonl", self.stats)
        _write_lines(meta / "tasks.jsonl", [{"task_index": i, "task": t} for i, t in enumerate(tasks)])


class _V30Writer:
    """Episodes appended to data files of about ``DATA_FILE_MB``; one row an episode in meta/episodes."""

    data_path = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"

    def __init__(self, root: Path, features: dict[str, dict[str, Any]]) -> None:
        self.root, self.hf = root, _hf_features(features, "List")
        self.rows: list[dict[str, Any]] = []
        self.stats: list[Stats] = []
        self.chunk = self.file = self.file_bytes = self.frames = 0
        self.writer: pq.ParquetWriter | None = None

    def add(self, index: int, table: pa.Table, stats: Stats, tasks: list[str], ilkit: dict[str, Any]) -> None:
        if self.writer is not None and self.file_bytes + table.nbytes > DATA_FILE_MB * 2**20:
            self.writer.close()
            self.writer, self.file_bytes = None, 0
            self.chunk, self.file = (self.chunk + 1, 0) if self.file == CHUNK_SIZE - 1 else (self.chunk, self.file + 1)
        table = _with_metadata(table, self.hf)
        if self.writer is None:
            path = self.root / self.data_path.format(chunk_index=self.chunk, file_index=self.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = pq.ParquetWriter(path, table.schema)
        self.writer.write_table(table)
        self.file_bytes += table.nbytes
        row = {"episode_index": index, "tasks": tasks, "length": table.num_rows, "data/chunk_index": self.chunk,
               "data/file_index": self.file, "dataset_from_index": self.frames,
               "dataset_to_index": self.frames + table.num_rows}
        row |= {f"stats/{name}/{k}": v.tolist() for name, s in stats.items() for k, v in s.items()}
        row |= {"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0, "ilkit": json.dumps(ilkit)}
        self.rows.append(row)
        self.stats.append(stats)
        self.frames += table.num_rows

    def layout(self) -> dict[str, Any]:
        return {"chunks_size": CHUNK_SIZE, "data_files_size_in_mb": DATA_FILE_MB, "video_files_size_in_mb": 200}

    def finish(self, tasks: list[str]) -> None:
        if self.writer is not None:
            self.writer.close()
        meta = self.root / "meta"
        (meta / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.Table.from_pylist(self.rows), meta / "episodes" / "chunk-000" / "file-000.parquet")
        pq.write_table(_tasks_table(tasks), meta / "tasks.parquet")
        _write_json(meta / "stats.json", _stats_json(aggregate_stats(self.stats)))


def _tasks_table(tasks: list[str]) -> pa.Table:
    """meta/tasks.parquet as pandas writes LeRobot's DataFrame: task_index, indexed by the task strings."""
    pandas_meta = {"index_columns": ["__index_level_0__"], "column_indexes": [],
                   "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                                "numpy_type": "int64", "metadata": None},
                               {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
                                "numpy_type": "object", "metadata": None}],
                   "creator": {"library": "pyarrow", "version": pa.__version__}, "pandas_version": "2.2.0"}
    table = pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()), "__index_level_0__": pa.array(tasks, pa.string())})
    return table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})


# ---- files --------------------------------------------------------------------------------------------------
def _check_free(out: Path) -> None:
    if out.exists() and not (out.is_dir() and not any(out.iterdir())):
        raise IlkitError(f"--out {out} already exists; choose a new folder")


@contextmanager
def _staging(out: Path) -> Iterator[Path]:
    """A fresh hidden folder beside ``out``, renamed to ``out`` when the block ends cleanly, removed when it
    raises (``out`` is checked by ``_check_free`` first)."""
    _check_free(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())  # (mkdtemp makes it 0700)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fps_out(fps: float) -> int | float:
    return int(fps) if float(fps).is_integer() else float(fps)


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=4) + "\n")


def _write_lines(path: Path, rows: list[dict[str, Any]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))


# ---- import -------------------------------------------------------------------------------------------------
def import_lerobot(path: str | Path, out: str | Path) -> LeRobotReport:
    """Reads the LeRobot dataset folder ``path`` (v2.0, v2.1 or v3.0) into a new ilkit dataset ``out`` (which
    must not exist, or be empty). Every metadata file, path and data file is checked before anything is
    written; a problem is a one-line ``IlkitError`` naming the file and field. Episodes an ilkit export wrote
    get back their source, interface, success, seed and tags; others are marked source and interface 'logged'."""
    from ilkit.data.interop.lerobot_read import read_source

    out = Path(out)
    _check_free(out)
    src = read_source(Path(path))
    with _staging(out) as tmp:
        ds = Dataset.create(tmp, src.info)
        for ep in src.iter_episodes():
            ds.add_episode(ep.obs, ep.action, ep.reward, ep.terminated, ep.truncated, source=ep.meta.source,
                           interface=ep.meta.interface, success=ep.meta.success, seed=ep.meta.seed, tags=ep.meta.tags,
                           extra=ep.extra)
    return LeRobotReport(str(out), src.version, len(ds), ds.num_steps)

"""Reading a LeRobot dataset folder for ``import_lerobot``: ``read_source`` checks all of it but the frame
values before anything is written; ``Source.iter_episodes`` then decodes one episode at a time.

Checked up front, each problem a one-line ``IlkitError`` naming the file and the field:

    meta/info.json   present, a JSON object, codebase_version v2.0, v2.1 or v3.0, fps > 0, total_episodes,
                     total_frames, features with a dtype and a shape each (no videos: ilkit reads images),
                     observation.state and action among them, data_path a template of LeRobot's own fields
    episodes         v2: meta/episodes.jsonl lines {episode_index, length, tasks}; v3: the columns of
                     meta/episodes/*/*.parquet; indices 0..N-1, N = total_episodes, lengths summing to total_frames
    paths            each data file data_path names stays inside the folder (no absolute path, no '..', no link
                     out), exists, is parquet, has a column for every feature and the episodes' row count
    ilkit metadata   the "ilkit" key of info.json and of each episode, where an ilkit export put them

Checked while converting: each episode's rows (its episode_index, frame_index 0..T-1) and values (shape,
dtype, finite numbers, PNGs that decode to the declared image shape).
"""

from __future__ import annotations

import io
import json
import string
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from ilkit.data.dataset import Episode
from ilkit.data.interop.lerobot import DONE, INDEX_COLUMNS, REWARD, TERMINATED, TRUNCATED
from ilkit.data.jsonl import read_json_object
from ilkit.data.schema import DatasetInfo, EpisodeMeta, Feature
from ilkit.errors import IlkitError

READS = ("v2.0", "v2.1", "v3.0")
_TEMPLATE_FIELDS = {"v2": {"episode_chunk", "episode_index"}, "v3": {"chunk_index", "file_index"}}
_V3_COLUMNS = ("episode_index", "length", "data/chunk_index", "data/file_index", "dataset_from_index", "dataset_to_index")


@dataclass
class _Ref:
    """Where one episode's frames are: its data file and, in v3, its first frame's global index."""

    meta: EpisodeMeta
    file: Path
    start: int = 0


@dataclass
class Source:
    """A checked LeRobot folder: the ilkit schema it maps to and where each episode's frames are."""

    root: Path
    version: str
    info: DatasetInfo
    columns: set[str]
    """The data files' columns that ``iter_episodes`` reads (features, next.*, indices)."""
    images: set[str]
    """The features LeRobot stores as images (PNG bytes a frame)."""
    episodes: list[_Ref] = field(default_factory=list)

    def iter_episodes(self) -> Iterator[Episode]:
        """Each episode's arrays, validated against the schema as they are decoded."""
        cached: tuple[Path, pa.Table] | None = None
        for ref in self.episodes:
            if cached is None or cached[0] != ref.file:
                cached = (ref.file, _read(ref.file, self.root, sorted(self.columns)))
            table = cached[1]
            if self.version == "v3.0":  # many episodes a file: this one's rows
                table = table.filter(pc.equal(table.column("episode_index"), ref.meta.index))
            yield self._episode(ref, table)

    def _episode(self, ref: _Ref, table: pa.Table) -> Episode:
        where = f"LeRobot dataset {self.root}: {_rel(ref.file, self.root)} episode {ref.meta.index}"
        T = ref.meta.length
        if table.num_rows != T:
            raise IlkitError(f"{where}: {table.num_rows} rows, but the episode metadata says length {T}")
        if not np.array_equal(_values(table, "episode_index", where), np.full(T, ref.meta.index)):
            raise IlkitError(f"{where}: column episode_index holds other episodes' frames")
        if not np.array_equal(_values(table, "frame_index", where), np.arange(T)):
            raise IlkitError(f"{where}: column frame_index is not 0..{T - 1} in order")
        if self.version == "v3.0" and "index" in self.columns and \
                not np.array_equal(_values(table, "index", where), ref.start + np.arange(T)):
            raise IlkitError(f"{where}: column index is not dataset_from_index..dataset_to_index - 1 ({ref.start}..{ref.start + T - 1})")
        arrays = {name: (_images(table, name, feat, where) if name in self.images
                         else _values(table, name, where).reshape(T, *feat.shape))
                  for name, feat in self.info.features.items()}
        zeros = np.zeros(T, dtype=bool)
        flag = {k: _values(table, k, where).astype(bool) if k in self.columns else zeros for k in (DONE, TERMINATED, TRUNCATED)}
        truncated = flag[TRUNCATED]
        terminated = flag[TERMINATED] if TERMINATED in self.columns else flag[DONE] & ~truncated
        reward = _values(table, REWARD, where).astype(np.float32) if REWARD in self.columns else np.zeros(T, np.float32)
        obs, action = arrays.pop("observation.state"), arrays.pop("action")
        return Episode(obs=obs, action=action, reward=reward, terminated=terminated, truncated=truncated, meta=ref.meta,
                       extra=arrays)


def read_source(root: Path) -> Source:
    """Checks the LeRobot folder ``root`` (see the module docstring) and returns what to convert."""
    where = f"LeRobot dataset {root}"
    if not root.is_dir():
        raise IlkitError(f"{where}: no such folder")
    if not (root / "meta" / "info.json").is_file():
        raise IlkitError(f"{where}: missing meta/info.json (not a LeRobot dataset?)")
    w = f"{where}: meta/info.json"
    raw = read_json_object(root / "meta" / "info.json", w)
    version = raw.get("codebase_version")
    if version not in READS:
        raise IlkitError(f"{w}: codebase_version {version!r} is not one ilkit reads ({', '.join(READS)})")
    fps = raw.get("fps")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not fps > 0:
        raise IlkitError(f"{w}: fps {fps!r} is not a number > 0")
    total_episodes, total_frames = (_int(raw, k, w, least=1) for k in ("total_episodes", "total_frames"))
    features = _features(raw.get("features"), w)
    ilkit = raw.get("ilkit", {})
    if not isinstance(ilkit, dict):
        raise IlkitError(f"{w}: field 'ilkit' must be a JSON object, got {ilkit!r}")
    info = _info(features, float(fps), ilkit, w)
    kind = "v2" if version.startswith("v2") else "v3"
    template = _template(raw.get("data_path"), _TEMPLATE_FIELDS[kind], w)
    if kind == "v2":
        episodes = _episodes_v2(root, template, _int(raw, "chunks_size", w, least=1), where)
    else:
        episodes = _episodes_v3(root, template, where)
    if len(episodes) != total_episodes:
        raise IlkitError(f"{w}: total_episodes is {total_episodes} but the episode metadata lists {len(episodes)}")
    if sum(r.meta.length for r in episodes) != total_frames:
        raise IlkitError(f"{w}: total_frames is {total_frames} but the episodes' lengths sum to "
                         f"{sum(r.meta.length for r in episodes)}")
    columns = {k for k, (dtype, _, _) in features.items() if dtype != "video"}
    _check_files(root, episodes, columns, version, where)
    images = {k for k, (dtype, _, _) in features.items() if dtype == "image"}
    return Source(root, version, info, columns, images, episodes)


# ---- meta/info.json -----------------------------------------------------------------------------------------
def _int(raw: dict[str, Any], key: str, where: str, least: int) -> int:
    v = raw.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or v < least:
        raise IlkitError(f"{where}: {key} {v!r} is not an integer >= {least}")
    return v


def _features(raw: Any, where: str) -> dict[str, tuple[str, tuple[int, ...], Any]]:
    """info.json's features as name -> (dtype, shape, names), each entry checked."""
    if not isinstance(raw, dict) or not raw:
        raise IlkitError(f"{where}: features must be a non-empty JSON object")
    out = {}
    for name, ft in raw.items():
        shape = ft.get("shape") if isinstance(ft, dict) else None
        if not isinstance(ft, dict) or not isinstance(ft.get("dtype"), str) or not isinstance(shape, list) \
                or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in shape):
            raise IlkitError(f"{where}: feature {name!r} needs a dtype string and a shape list of integers >= 1, got {ft!r}")
        out[name] = (ft["dtype"], tuple(shape), ft.get("names"))
    return out


def _info(features: dict[str, tuple[str, tuple[int, ...], Any]], fps: float, ilkit: dict[str, Any], where: str) -> DatasetInfo:
    """The ilkit schema: LeRobot's features (images as uint8 (H, W, C), zstd-coded), or the ones an ilkit export
    recorded in the "ilkit" key when they agree with them (they add discrete choices and codecs)."""
    mine: dict[str, Feature] = {}
    for name, (dtype, shape, names) in features.items():
        if name in INDEX_COLUMNS or name in (REWARD, DONE, TERMINATED, TRUNCATED):
            continue
        if dtype == "video":
            raise IlkitError(f"{where}: feature {name!r} is stored as video; ilkit imports LeRobot image features, "
                             "not videos (yet)")
        if dtype == "image":
            if len(shape) != 3:
                raise IlkitError(f"{where}: image feature {name!r} has shape {list(shape)}, expected 3 dimensions")
            chw = isinstance(names, list) and len(names) == 3 and names[0] in ("channel", "channels")
            mine[name] = Feature("uint8", (shape[1], shape[2], shape[0]) if chw else shape, codec="zstd")
        elif len(shape) != 1:
            raise IlkitError(f"{where}: feature {name!r} has shape {list(shape)}; ilkit imports 1-D features and images")
        else:
            try:
                mine[name] = Feature(dtype, shape)
            except IlkitError as e:
                raise IlkitError(f"{where}: feature {name!r}: {e}") from None
    declared = ilkit.get("features")
    if declared is not None:
        if not isinstance(declared, dict) or set(declared) != set(mine):
            raise IlkitError(f"{where}: ilkit.features must name the same features as features ({', '.join(mine)})")
        for name, d in declared.items():
            theirs = _feature(name, d, where)
            if (theirs.dtype, theirs.shape) != (mine[name].dtype, mine[name].shape):
                raise IlkitError(f"{where}: ilkit.features {name!r} is {theirs.dtype} {theirs.shape} but features says "
                                 f"{mine[name].dtype} {mine[name].shape}")
            mine[name] = theirs
    env_id = ilkit.get("env_id", "lerobot")
    extra = ilkit.get("extra", {})
    return DatasetInfo.from_json({"env_id": env_id, "fps": fps, "features": {k: f.to_json() for k, f in mine.items()},
                                  "extra": extra, "format_version": ilkit.get("format_version", 1)}, where=where)


def _feature(name: str, d: Any, where: str) -> Feature:
    try:
        return Feature.from_json(d)
    except (IlkitError, KeyError, TypeError) as e:
        raise IlkitError(f"{where}: ilkit.features {name!r}: {e}") from None


def _template(value: Any, allowed: set[str], where: str) -> str:
    """``data_path``, checked to use only LeRobot's own fields (no attribute or item lookups)."""
    if not isinstance(value, str) or not value:
        raise IlkitError(f"{where}: data_path {value!r} is not a path template")
    try:
        names = [f for _, f, _, _ in string.Formatter().parse(value) if f is not None]
    except ValueError as e:
        raise IlkitError(f"{where}: data_path {value!r} is not a path template ({e})") from None
    bad = [n for n in names if n not in allowed]
    if bad:
        raise IlkitError(f"{where}: data_path {value!r} uses {{{bad[0]}}}; this layout's fields are "
                         f"{', '.join('{' + a + '}' for a in sorted(allowed))}")
    return value


def inside(root: Path, rel: str, where: str) -> Path:
    """``root / rel`` if that stays inside ``root`` (no absolute path, no '..', no link that leads out)."""
    p = Path(rel)
    if p.is_absolute() or ".." in p.parts:
        raise IlkitError(f"{where}: path {rel!r} leaves the dataset folder")
    full = root / p
    if not full.resolve().is_relative_to(root.resolve()):
        raise IlkitError(f"{where}: path {rel!r} is a link that leads out of the dataset folder")
    return full


def _rel(path: Path, root: Path) -> str:
    return str(path.relative_to(root)) if path.is_relative_to(root) else str(path)


# ---- episodes -----------------------------------------------------------------------------------------------
def _meta(index: int, length: Any, tasks: Any, ilkit: Any, where: str) -> EpisodeMeta:
    """One episode's ilkit metadata: its "ilkit" entry where an ilkit export wrote one, else 'logged' data."""
    if isinstance(length, bool) or not isinstance(length, int) or length < 1:
        raise IlkitError(f"{where}: length {length!r} is not an integer >= 1")
    if tasks is not None and (not isinstance(tasks, list) or not all(isinstance(t, str) for t in tasks)):
        raise IlkitError(f"{where}: tasks {tasks!r} is not a list of strings")
    if ilkit is None:
        return EpisodeMeta(index, length, source="logged", interface="logged", tags={"lerobot_tasks": tasks} if tasks else {})
    if not isinstance(ilkit, dict):
        raise IlkitError(f"{where}: field 'ilkit' must be a JSON object, got {ilkit!r}")
    try:
        return EpisodeMeta.from_json({**ilkit, "index": index, "length": length})
    except (IlkitError, TypeError) as e:
        raise IlkitError(f"{where}: ilkit: {e}") from None


def _episodes_v2(root: Path, template: str, chunks_size: int, where: str) -> list[_Ref]:
    path = root / "meta" / "episodes.jsonl"
    if not path.is_file():
        raise IlkitError(f"{where}: missing meta/episodes.jsonl")
    refs = []
    for n, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        w = f"{where}: meta/episodes.jsonl line {n}"
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            raise IlkitError(f"{w} is not valid JSON ({e.msg})") from None
        if not isinstance(row, dict) or row.get("episode_index") != len(refs) or isinstance(row.get("episode_index"), bool):
            got = row.get("episode_index") if isinstance(row, dict) else row
            raise IlkitError(f"{w}: episode_index {got!r}, expected {len(refs)} (episodes 0..N-1 in order)")
        i = len(refs)
        file = inside(root, template.format(episode_chunk=i // chunks_size, episode_index=i), f"{where}: meta/info.json data_path")
        refs.append(_Ref(_meta(i, row.get("length"), row.get("tasks"), row.get("ilkit"), w), file))
    return refs


def _episodes_v3(root: Path, template: str, where: str) -> list[_Ref]:
    files = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    if not files:
        raise IlkitError(f"{where}: missing meta/episodes/chunk-*/file-*.parquet")
    refs = []
    for f in files:
        w = f"{where}: {_rel(f, root)}"
        inside(root, _rel(f, root), w)
        table = _read(f, root, None)
        missing = [c for c in _V3_COLUMNS if c not in table.column_names]
        if missing:
            raise IlkitError(f"{w}: no column {missing[0]!r}")
        for row in table.select([c for c in (*_V3_COLUMNS, "tasks", "ilkit") if c in table.column_names]).to_pylist():
            i = len(refs)
            ew = f"{w} episode {i}"
            if row["episode_index"] != i:
                raise IlkitError(f"{ew}: episode_index {row['episode_index']!r}, expected {i} (episodes 0..N-1 in order)")
            for key in _V3_COLUMNS[2:]:
                if isinstance(row[key], bool) or not isinstance(row[key], int) or row[key] < 0:
                    raise IlkitError(f"{ew}: {key} {row[key]!r} is not an integer >= 0")
            ilkit = row.get("ilkit")
            if isinstance(ilkit, str):
                try:
                    ilkit = json.loads(ilkit)
                except json.JSONDecodeError as e:
                    raise IlkitError(f"{ew}: column ilkit is not valid JSON ({e.msg})") from None
            meta = _meta(i, row["length"], row.get("tasks"), ilkit, ew)
            if row["dataset_to_index"] - row["dataset_from_index"] != meta.length:
                raise IlkitError(f"{ew}: dataset_from_index..dataset_to_index spans "
                                 f"{row['dataset_to_index'] - row['dataset_from_index']} frames, length says {meta.length}")
            file = inside(root, template.format(chunk_index=row["data/chunk_index"], file_index=row["data/file_index"]),
                          f"{where}: meta/info.json data_path")
            refs.append(_Ref(meta, file, row["dataset_from_index"]))
    return refs


# ---- data files ---------------------------------------------------------------------------------------------
def _check_files(root: Path, episodes: list[_Ref], columns: set[str], version: str, where: str) -> None:
    """Each data file exists, is parquet, has every column and as many rows as its episodes."""
    rows: dict[Path, int] = {}
    for ref in episodes:
        rows[ref.file] = rows.get(ref.file, 0) + ref.meta.length
    for file, expected in rows.items():
        w = f"{where}: {_rel(file, root)}"
        if not file.is_file():
            raise IlkitError(f"{w}: missing (a data file named by meta/info.json data_path)")
        try:
            meta = pq.read_metadata(file)
            names = set(meta.schema.to_arrow_schema().names)
        except (pa.ArrowInvalid, OSError) as e:
            raise IlkitError(f"{w}: not a readable parquet file ({e})") from None
        missing = sorted(columns - names)
        if missing:
            raise IlkitError(f"{w}: no column {missing[0]!r} (a feature in meta/info.json)")
        if meta.num_rows != expected:
            raise IlkitError(f"{w}: {meta.num_rows} rows, but its episodes' lengths sum to {expected}")


def _read(path: Path, root: Path, columns: list[str] | None) -> pa.Table:
    try:
        return pq.read_table(path, columns=columns)
    except (pa.ArrowInvalid, OSError) as e:
        raise IlkitError(f"LeRobot dataset {root}: {_rel(path, root)}: not a readable parquet file ({e})") from None


def _values(table: pa.Table, name: str, where: str) -> np.ndarray:
    """A scalar or fixed-length list column as (T,) or (T * D,) values; nulls are an error."""
    col = table.column(name).combine_chunks()
    if pa.types.is_list(col.type) or pa.types.is_fixed_size_list(col.type) or pa.types.is_large_list(col.type):
        if col.null_count or col.flatten().null_count:
            raise IlkitError(f"{where}: column {name!r} has missing values")
        return col.flatten().to_numpy(zero_copy_only=False)
    if col.null_count or pa.types.is_struct(col.type):
        raise IlkitError(f"{where}: column {name!r} has missing values or is not numeric")
    return col.to_numpy(zero_copy_only=False)


def _images(table: pa.Table, name: str, feat: Feature, where: str) -> np.ndarray:
    """An HF Image column ({bytes, path} a frame, bytes embedded) decoded to (T, H, W, C) uint8."""
    from PIL import Image, UnidentifiedImageError

    col = table.column(name).combine_chunks()
    if not pa.types.is_struct(col.type) or col.type.get_field_index("bytes") < 0:
        raise IlkitError(f"{where}: column {name!r} is not an image column ({{bytes, path}} a frame)")
    out = np.empty((len(col), *feat.shape), dtype=np.uint8)
    for t, data in enumerate(col.field("bytes").to_pylist()):
        if data is None:
            raise IlkitError(f"{where}: {name} frame {t} has no embedded image bytes (only a path); ilkit reads embedded images")
        try:
            img = np.asarray(Image.open(io.BytesIO(data)))
        except (UnidentifiedImageError, OSError, ValueError) as e:
            raise IlkitError(f"{where}: {name} frame {t} is not a readable image ({e})") from None
        if img.dtype != np.uint8 or img.reshape(-1).size != out[t].size or img.shape[:2] != feat.shape[:2]:
            raise IlkitError(f"{where}: {name} frame {t} is {img.dtype} {img.shape}, declared uint8 {feat.shape}")
        out[t] = img.reshape(feat.shape)
    return out

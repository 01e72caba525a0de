"""Crash-safe episode datasets: one parquet file per episode, committed by a line in episodes.jsonl.

Write protocol for one episode (a process killed at any moment loses at most the episode in progress):

    1. data/.episode_NNNNNN.parquet.tmp   written, flushed, fsynced
    2. rename to data/episode_NNNNNN.parquet, fsync the directory
    3. append one line to meta/episodes.jsonl, fsync   <- the commit point

Writers append one at a time (an exclusive lock on episodes.jsonl while each appends), so two
processes collecting into one dataset interleave their episodes rather than overwrite each other's.
On load, a truncated last jsonl line, an orphan temporary file, or a parquet file without its jsonl line
is reported (one line each, also kept in ``Dataset.problems``) and ignored. Anything else that disagrees
with the schema is an error naming the dataset, the episode and the field.

``ilkit edit`` (``ilkit.data.edit``) never changes these files: it swaps in a new directory under the
same lock, so a writer that waited for the lock checks that its episodes.jsonl is still the dataset's
(``open_locked_log``) and rereads the log when it is not.
"""

from __future__ import annotations

import json
import logging
import os
import re
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ilkit.data.schema import (
    ACTION,
    FRAME_INDEX,
    OBS,
    REWARD,
    TERMINATED,
    TIMESTAMP,
    TRUNCATED,
    DatasetInfo,
    EpisodeMeta,
    Feature,
    is_image,
)
from ilkit.data.columns import FEATURES_KEY, check_array, from_column, to_column, write_episode_table
from ilkit.data.jsonl import read_json_object
from ilkit.data.lock import lock_file
from ilkit.errors import IlkitError

log = logging.getLogger("ilkit")

_EPISODE_RE = re.compile(r"^episode_(\d{6})\.parquet$")
_TMP_RE = re.compile(r"^\.episode_(\d{6})\.parquet\.tmp$")


@dataclass
class Episode:
    """One episode in memory: per-step arrays (T, *shape) and its metadata."""

    obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    meta: EpisodeMeta
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.action)


@dataclass
class StepArrays:
    """Several episodes concatenated along time, with the episode of every step."""

    obs: np.ndarray  # (N, *obs_shape)
    action: np.ndarray  # (N, *action_shape)
    episode: np.ndarray  # (N,) position of the step's episode in ``metas``
    metas: list[EpisodeMeta]
    images: dict[str, np.ndarray] = field(default_factory=dict)
    """Camera images per feature name (``schema.is_image``): (N, H, W, C) uint8, in step order."""

    @property
    def starts(self) -> np.ndarray:
        """(E,) first global step of each episode."""
        lengths = np.array([m.length for m in self.metas], dtype=np.int64)
        return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)

    @property
    def ends(self) -> np.ndarray:
        """(E,) last global step (inclusive) of each episode."""
        lengths = np.array([m.length for m in self.metas], dtype=np.int64)
        return np.cumsum(lengths).astype(np.int64) - 1


def _read_from(path: Path, offset: int) -> bytes:
    """``path``'s bytes from ``offset`` on."""
    with open(path, "rb") as f:
        f.seek(offset)
        return f.read()


def _write_all(fd: int, data: bytes) -> None:
    """Writes all of ``data`` to ``fd`` (an append-mode file), or raises the OSError that stopped it."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def edit_backup_path(root: Path) -> Path:
    """Where an edit that cannot swap directories atomically keeps the original for a moment:
    ``PARENT/.NAME.edit-backup``."""
    return root.parent / f".{root.name}.edit-backup"


def _layout(features: dict[str, Feature]) -> dict[str, Feature]:
    """The features without their codecs: what a reader gets back, whichever way the files are encoded."""
    return {k: replace(f, codec=None) for k, f in features.items()}


def _file_id(st: os.stat_result) -> tuple[int, int]:
    return st.st_dev, st.st_ino


def open_locked_log(root: Path) -> tuple[BinaryIO, bool]:
    """``root``'s meta/episodes.jsonl opened for appending under its exclusive lock (released when the
    file closes), and whether the file was replaced while this waited for the lock (an edit swapped in a
    new directory: the lock then is taken again on the new file)."""
    path = root / "meta" / "episodes.jsonl"
    replaced = False
    while True:
        try:
            f = open(path, "ab")
        except FileNotFoundError:
            raise IlkitError(f"dataset {root}: meta/episodes.jsonl is gone (the directory was moved or removed, "
                             "or an edit is swapping it in); open the dataset again") from None
        try:
            lock_file(f)
            if _file_id(os.fstat(f.fileno())) == _file_id(os.stat(path)):
                return f, replaced
        except FileNotFoundError:
            pass  # renamed away after we opened it: take the new one
        except BaseException:
            f.close()
            raise
        f.close()
        replaced = True


def _recorded_features(table: pa.Table | pa.Schema) -> dict[str, Any]:
    """The features an episode file says it was written for (``FEATURES_KEY``; empty for older files)."""
    raw = ((table if isinstance(table, pa.Schema) else table.schema).metadata or {}).get(FEATURES_KEY)
    try:
        out = json.loads(raw) if raw is not None else {}
    except (json.JSONDecodeError, UnicodeDecodeError):
        out = None
    if not isinstance(out, dict):
        raise IlkitError(f"its {FEATURES_KEY.decode()} metadata is not a JSON object")
    return out


def _describe(feature: Any) -> str:
    if not isinstance(feature, dict):
        return repr(feature)
    choices = f", {feature['choices']} choices" if feature.get("choices") is not None else ""
    return f"{feature.get('dtype')} {tuple(feature.get('shape') or ())}{choices}"


class Dataset:
    """A dataset directory: open it to read, ``create`` it to write, ``add_episode`` to append."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        info_path = self.root / "meta" / "info.json"
        if not self.root.is_dir():
            backup = edit_backup_path(self.root)
            if not self.root.exists() and backup.is_dir():
                raise IlkitError(f"dataset {self.root}: no such directory, but an edit was interrupted: the original is at "
                                 f"{backup} (rename it back to {self.root.name})")
            raise IlkitError(f"dataset {self.root}: {'a file, not a dataset directory' if self.root.exists() else 'no such directory'}")
        if not info_path.is_file():
            raise IlkitError(f"dataset {self.root}: missing meta/info.json (not an ilkit dataset?)")
        self._check_inside([info_path])
        where = f"dataset {self.root}: meta/info.json"
        self.info = DatasetInfo.from_json(read_json_object(info_path, where), where=where)
        self.problems: list[str] = []
        self.episodes: list[EpisodeMeta] = []
        self._good_jsonl_bytes = 0
        self._verified: set[int] = set()
        """Episodes whose file matched its checksum (read whole once; later reads take only the columns asked for)."""
        self.log_id: tuple[int, int] | None = None
        """(device, inode) of meta/episodes.jsonl when it was last read: an edit that swaps in a new
        directory changes it."""
        self._scan()

    # ---- creation -------------------------------------------------------------------------------------
    @classmethod
    def create(cls, root: str | Path, info: DatasetInfo, *, exist_ok: bool = False) -> "Dataset":
        """Creates an empty dataset (or opens an existing one with the same schema when ``exist_ok``)."""
        root = Path(root)
        info_path = root / "meta" / "info.json"
        if info_path.exists():
            if not exist_ok:
                raise IlkitError(f"dataset {root} already exists (choose another --out or remove it)")
            ds = cls(root)
            if _layout(ds.info.features) != _layout(info.features):  # (the existing codecs keep writing)
                raise IlkitError(f"dataset {root} exists with a different feature schema; use a new --out")
            if ds.info.env_id != info.env_id:
                raise IlkitError(f"dataset {root} holds env {ds.info.env_id!r}, not {info.env_id!r}; use a new --out")
            had, want = ds.info.extra.get("env_kwargs", {}), info.extra.get("env_kwargs", {})
            if had != want:  # one dataset, one set of env options: eval replays the recorded ones
                raise IlkitError(f"dataset {root} was collected with env options {had}, not {want}; use a new --out")
            return ds
        if root.exists() and not root.is_dir():
            raise IlkitError(f"dataset {root}: a file, not a dataset directory; choose another --out")
        if root.is_dir() and {e.name for e in root.iterdir()} - {"meta", "data"}:  # (an interrupted create leaves only these)
            raise IlkitError(f"{root} holds files but no dataset (no meta/info.json); choose another --out or an empty directory")
        (root / "meta").mkdir(parents=True, exist_ok=True)
        (root / "data").mkdir(exist_ok=True)
        tmp = info_path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(info.to_json(), indent=2) + "\n")
        os.replace(tmp, info_path)
        (root / "meta" / "episodes.jsonl").touch()
        return cls(root)

    # ---- scanning -------------------------------------------------------------------------------------
    def _scan(self) -> None:
        jsonl = self.root / "meta" / "episodes.jsonl"
        data = self.root / "data"
        raw, self.log_id = b"", None
        if jsonl.exists():
            with open(jsonl, "rb") as f:  # the identity and the bytes of one file, even if it is swapped meanwhile
                self.log_id = _file_id(os.fstat(f.fileno()))
                raw = f.read()
        lines = raw.split(b"\n")
        tail = lines.pop()  # bytes after the last newline: empty unless the last write was cut
        good = 0
        for n, line in enumerate(lines, start=1):
            if not line.strip():
                good += len(line) + 1
                continue
            try:
                obj = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError) as e:
                if n == len(lines) and not tail:
                    tail = line  # a complete-looking but unparsable last line: also an interrupted write
                    break
                raise IlkitError(f"dataset {self.root}: meta/episodes.jsonl line {n} is corrupt (not valid JSON: {e})") from None
            try:  # valid JSON that breaks the schema is never a torn write: an error, even on the last line
                meta = EpisodeMeta.from_json(obj)
            except (TypeError, ValueError, KeyError, IlkitError) as e:
                raise IlkitError(f"dataset {self.root}: meta/episodes.jsonl line {n} is corrupt ({e})") from None
            if meta.index != len(self.episodes):
                raise IlkitError(
                    f"dataset {self.root}: meta/episodes.jsonl line {n} has index {meta.index}, expected {len(self.episodes)}"
                )
            self.episodes.append(meta)
            good += len(line) + 1
        self._good_jsonl_bytes = good
        if tail.strip():
            self._report(f"meta/episodes.jsonl: ignoring a truncated last line ({len(tail)} bytes, an interrupted write)")
        names = sorted(os.listdir(data)) if data.is_dir() else []
        for name in names:
            if _TMP_RE.match(name):
                self._report(f"data/{name}: ignoring an orphan temporary file (an episode interrupted while writing)")
            elif (m := _EPISODE_RE.match(name)) and int(m.group(1)) >= len(self.episodes):
                self._report(f"data/{name}: ignoring an episode file with no line in meta/episodes.jsonl (not committed)")
        for meta in self.episodes:
            if not self.episode_path(meta.index).is_file():
                raise IlkitError(f"dataset {self.root}: episode {meta.index} is listed but data/{self.episode_path(meta.index).name} is missing")
        self._check_inside([jsonl, *(self.episode_path(m.index) for m in self.episodes)])

    def _check_inside(self, paths: Iterable[Path]) -> None:
        """Every file the dataset reads lies inside its folder: a link that leads out of it is refused."""
        top = self.root.resolve()
        for path in paths:
            if path.exists() and not path.resolve().is_relative_to(top):
                raise IlkitError(f"dataset {self.root}: {path.relative_to(self.root)} links to {path.resolve()}, outside the "
                                 "dataset folder; copy the file into the dataset instead of linking it")

    def _report(self, msg: str) -> None:
        self.problems.append(msg)
        log.warning("dataset %s: %s", self.root, msg)

    # ---- basic facts ----------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.episodes)

    @property
    def num_steps(self) -> int:
        return sum(m.length for m in self.episodes)

    def episode_path(self, index: int) -> Path:
        return self.root / "data" / f"episode_{index:06d}.parquet"

    # ---- writing --------------------------------------------------------------------------------------
    def add_episode(
        self,
        obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray | None = None,
        terminated: np.ndarray | None = None,
        truncated: np.ndarray | None = None,
        *,
        source: str = "expert",
        interface: str = "scripted",
        success: bool | None = None,
        seed: int | None = None,
        tags: dict[str, Any] | None = None,
        extra: dict[str, np.ndarray] | None = None,
    ) -> EpisodeMeta:
        """Validates and appends one episode; returns its committed metadata.

        Appends are one at a time across processes: each holds an exclusive lock on meta/episodes.jsonl
        while it writes, and first takes in the episodes another writer committed since this object last
        read the log, so two writers never write the same index."""
        log_file, _ = open_locked_log(self.root)
        with log_file:  # the lock is released when the file closes
            self._catch_up()
            return self._append(log_file, obs, action, reward, terminated, truncated, source=source, interface=interface,
                                success=success, seed=seed, tags=tags, extra=extra)

    def _append(self, log_file: BinaryIO, obs: np.ndarray, action: np.ndarray, reward: np.ndarray | None,
                terminated: np.ndarray | None, truncated: np.ndarray | None, *, source: str, interface: str,
                success: bool | None, seed: int | None, tags: dict[str, Any] | None,
                extra: dict[str, np.ndarray] | None) -> EpisodeMeta:
        index = len(self.episodes)
        where = f"dataset {self.root} episode {index}"
        length = len(action)
        if length == 0:
            raise IlkitError(f"{where}: empty episode (no steps)")
        meta = EpisodeMeta(index=index, length=length, source=source, interface=interface,
                           success=None if success is None else bool(success), seed=seed, tags=dict(tags or {}))  # (crc32 below)
        cols: dict[str, pa.Array] = {}
        for key, arr in ((OBS, obs), (ACTION, action)):
            feat = self.info.features[key]
            cols[key] = to_column(check_array(key, where, arr, feat, length), feat)
        for key, arr in (extra or {}).items():
            if key not in self.info.features:
                raise IlkitError(f"{where}: extra column {key!r} is not declared in meta/info.json features")
            feat = self.info.features[key]
            cols[key] = to_column(check_array(key, where, arr, feat, length), feat)
        zeros = np.zeros(length)
        flags = np.zeros(length, dtype=bool)
        for key, arr, dtype in ((REWARD, reward, np.float32), (TERMINATED, terminated, bool), (TRUNCATED, truncated, bool)):
            arr = np.asarray(zeros if arr is None and dtype is np.float32 else flags if arr is None else arr)
            if arr.shape != (length,):
                raise IlkitError(f"{where}: {key} has shape {arr.shape}, expected ({length},)")
            if dtype is np.float32 and not np.all(np.isfinite(arr)):
                raise IlkitError(f"{where}: {key} has NaN or inf")
            cols[key] = pa.array(arr.astype(dtype))
        frames = np.arange(length, dtype=np.int64)
        cols[TIMESTAMP] = pa.array((frames / self.info.fps).astype(np.float32))
        cols[FRAME_INDEX] = pa.array(frames)
        cols["episode_index"] = pa.array(np.full(length, index, dtype=np.int64))
        table = pa.table(cols)

        final = self.episode_path(index)
        tmp = final.with_name(f".{final.name}.tmp")
        sink = pa.BufferOutputStream()
        write_episode_table(table, sink, self.info.features)
        data = sink.getvalue()
        meta = replace(meta, crc32=zlib.crc32(data))
        line = meta.to_json_line().encode()
        try:
            with open(tmp, "wb") as f:
                f.write(data)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, final)
            _fsync_dir(final.parent)
            _write_all(log_file.fileno(), line)  # (unbuffered: a failed write leaves nothing to flush at close)
            os.fsync(log_file.fileno())
        except OSError as e:  # disk full, a file-size limit, an unwritable folder: undo this episode, keep the rest
            self._undo_append(log_file, tmp, final)
            raise IlkitError(f"{where}: cannot write it ({e.strerror or e}); the dataset keeps its {index} committed "
                             "episodes") from None
        self._good_jsonl_bytes += len(line)
        self.episodes.append(meta)
        return meta

    def _undo_append(self, log_file: BinaryIO, tmp: Path, final: Path) -> None:
        """After a failed append: the log cut back to its committed lines and the episode's files removed
        (whatever of this is impossible, the next open reports and ignores)."""
        for undo in (lambda: log_file.truncate(self._good_jsonl_bytes), lambda: tmp.unlink(missing_ok=True),
                     lambda: final.unlink(missing_ok=True)):
            try:
                undo()
            except OSError:
                pass

    def _catch_up(self) -> None:
        """Under the append lock: rereads the log if another writer committed lines since this object read
        it, then drops a truncated last line (a writer killed mid-append) so that the next line starts cleanly."""
        jsonl = self.root / "meta" / "episodes.jsonl"
        st = jsonl.stat()
        size = st.st_size
        if (_file_id(st) != self.log_id or size < self._good_jsonl_bytes  # (another file: an edit renumbered the episodes)
                or (size > self._good_jsonl_bytes and b"\n" in _read_from(jsonl, self._good_jsonl_bytes))):
            self.episodes, self.problems, self._verified = [], [], set()
            self._scan()
        if jsonl.stat().st_size != self._good_jsonl_bytes:
            with open(jsonl, "r+b") as f:
                f.truncate(self._good_jsonl_bytes)
                f.flush()
                os.fsync(f.fileno())

    # ---- reading --------------------------------------------------------------------------------------
    def _read_table(self, index: int, columns: list[str] | None = None) -> pa.Table:
        """Episode ``index``'s parquet (or only ``columns`` of it), checked against its committed length."""
        if not 0 <= index < len(self.episodes):
            raise IlkitError(f"dataset {self.root}: no episode {index} (it has {len(self.episodes)})")
        meta, name = self.episodes[index], self.episode_path(index).name
        where = f"dataset {self.root} episode {index}"
        source: Any = self.episode_path(index)
        if meta.crc32 is not None and index not in self._verified:  # the whole file, once per Dataset object
            data = source.read_bytes()
            if zlib.crc32(data) != meta.crc32:
                raise IlkitError(f"{where}: cannot read data/{name}: it does not match its checksum in meta/episodes.jsonl (the file "
                                 f"is damaged or was changed): restore it, or drop the episode (ilkit edit --delete-episodes {index})")
            self._verified.add(index)
            source = pa.BufferReader(data)
        try:
            with pq.ParquetFile(source) as f:
                names, schema = f.schema_arrow.names, f.schema_arrow
                missing = [c for c in columns or [] if c not in names]
                if missing:
                    raise IlkitError(f"{where}: column {missing[0]!r} is missing from data/{name}")
                table = f.read(columns=None if columns is None else [*columns, *([FRAME_INDEX] if FRAME_INDEX in names else [])])
        except (pa.ArrowException, OSError) as e:
            raise IlkitError(f"{where}: cannot read data/{name} ({' '.join(str(e).split())[:300]})") from None
        try:
            undeclared = sorted(set(_recorded_features(schema)) - set(self.info.features))
        except IlkitError as e:
            raise IlkitError(f"{where}: data/{name}: {e}") from None
        if undeclared:  # (read without it, the feature would be lost without a word)
            raise IlkitError(f"{where}: data/{name} holds feature {undeclared[0]!r}, which meta/info.json does not declare; "
                             "restore meta/info.json")
        if table.num_rows != meta.length:
            raise IlkitError(f"{where}: parquet has {table.num_rows} rows but meta/episodes.jsonl says length {meta.length}")
        if FRAME_INDEX in table.column_names:
            frames = table.column(FRAME_INDEX)
            if not pa.types.is_integer(frames.type) or frames.null_count or not np.array_equal(
                    frames.to_numpy(), np.arange(meta.length)):
                raise IlkitError(f"{where}: data/{name} column {FRAME_INDEX!r} is not 0..{meta.length - 1} in order (rows were "
                                 "moved or lost)")
            if columns is not None and FRAME_INDEX not in columns:
                table = table.drop([FRAME_INDEX])
        return table

    def _feature(self, index: int, table: pa.Table, key: str) -> np.ndarray:
        """Column ``key`` of episode ``index``'s table, decoded and validated against its feature."""
        feat, where = self.info.features[key], f"dataset {self.root} episode {index}"
        if key not in table.column_names:
            raise IlkitError(f"{where}: column {key!r} is missing from data/{self.episode_path(index).name}")
        try:
            arr = from_column(table.column(key), feat)
        except (ValueError, pa.ArrowException) as e:
            raise IlkitError(f"{where}: {key} does not match its declared shape {feat.shape} ({' '.join(str(e).split())[:300]})") from None
        arr = check_array(key, where, arr, feat, table.num_rows)
        try:
            recorded = _recorded_features(table).get(key)
        except IlkitError as e:
            raise IlkitError(f"{where}: data/{self.episode_path(index).name}: {e}") from None
        declared = {**feat.to_json(), "codec": None}
        if recorded is not None and recorded != declared:  # (a file from before features were recorded has none)
            raise IlkitError(f"{where}: meta/info.json declares {key} as {_describe(declared)} but data/"
                             f"{self.episode_path(index).name} was written as {_describe(recorded)}; restore meta/info.json")
        return arr

    def load_episode(self, index: int, *, images: bool = True) -> Episode:
        """Reads and validates one committed episode (``images=False``: without its camera images)."""
        keys = [k for k in self.info.features if images or not is_image(k)]
        columns = None
        if not images and len(keys) < len(self.info.features):
            try:  # every column of the file but the images (an old file may lack reward or flag columns)
                columns = [c for c in pq.read_schema(self.episode_path(index)).names if not is_image(c)]
            except (pa.ArrowInvalid, OSError):
                columns = None  # _read_table reports the unreadable file in one line
        table = self._read_table(index, columns)
        meta, where = self.episodes[index], f"dataset {self.root} episode {index}"
        arrays = {key: self._feature(index, table, key) for key in keys}

        def col(name: str, dtype: Any) -> np.ndarray:  # every file ilkit writes has them: a missing one is damage
            if name not in table.column_names:
                raise IlkitError(f"{where}: column {name!r} is missing from data/{self.episode_path(index).name}")
            column = table.column(name)
            want = pa.float32() if dtype is np.float32 else pa.bool_()
            if column.type != want or column.null_count:
                raise IlkitError(f"{where}: column {name!r} of data/{self.episode_path(index).name} is {column.type}"
                                 f"{' with nulls' if column.null_count else ''}, not {want}")
            return column.to_numpy().astype(dtype)

        obs, action = arrays.pop(OBS), arrays.pop(ACTION)
        return Episode(obs=obs, action=action, reward=col(REWARD, np.float32), terminated=col(TERMINATED, bool),
                       truncated=col(TRUNCATED, bool), meta=meta, extra=arrays)

    def load_column(self, name: str, indices: Sequence[int] | None = None) -> np.ndarray:
        """Every step of feature ``name`` for the chosen episodes (default: all), (N, *shape) in the declared dtype.

        Rows are in the order of ``load_steps(indices)``: row i is the step of ``load_steps(indices).obs[i]``,
        so a window sampler indexes it with the same step indices. Only this column is read from each file,
        into one array allocated up front (no second copy while concatenating): this is the decoded cache a
        training loader keeps in RAM for image columns (uint8; a 96x96x3 frame is 27.6 kB, 500 PushT episodes
        of 300 steps 4.1 GB). Convert gathered batches to float, never the whole cache."""
        if name not in self.info.features:
            raise IlkitError(f"dataset {self.root}: no feature {name!r} (it has {', '.join(self.info.features)})")
        chosen = list(range(len(self.episodes)) if indices is None else indices)
        if not chosen:
            raise IlkitError(f"dataset {self.root}: no episodes to load")
        for i in chosen:
            if not 0 <= i < len(self.episodes):
                raise IlkitError(f"dataset {self.root}: no episode {i} (it has {len(self.episodes)})")
        feat = self.info.features[name]
        steps = sum(self.episodes[i].length for i in chosen)
        first = self._feature(chosen[0], self._read_table(chosen[0], [name]), name)  # (the declared shape checked before allocating)
        try:
            out = np.empty((steps, *feat.shape), dtype=feat.dtype)
        except (MemoryError, ValueError):
            raise IlkitError(f"dataset {self.root}: {name} of {steps} steps of shape {feat.shape} does not fit in memory "
                             "(check the lengths in meta/episodes.jsonl, or load fewer episodes)") from None
        out[:len(first)] = first
        at = len(first)
        for i in chosen[1:]:
            arr = self._feature(i, self._read_table(i, [name]), name)
            out[at:at + len(arr)] = arr
            at += len(arr)
        return out

    def iter_episodes(self, indices: Iterable[int] | None = None) -> Iterable[Episode]:
        for i in range(len(self.episodes)) if indices is None else indices:
            yield self.load_episode(i)

    def load_steps(self, indices: Sequence[int] | None = None) -> StepArrays:
        """Concatenates the chosen episodes (default: all) into flat per-step arrays (camera images in ``images``)."""
        eps = [self.load_episode(i, images=False) for i in (range(len(self.episodes)) if indices is None else indices)]
        if not eps:
            raise IlkitError(f"dataset {self.root}: no episodes to load")
        return StepArrays(
            obs=np.concatenate([e.obs for e in eps]),
            action=np.concatenate([e.action for e in eps]),
            episode=np.concatenate([np.full(len(e), i, dtype=np.int64) for i, e in enumerate(eps)]),
            metas=[e.meta for e in eps],
            images={name: self.load_column(name, [e.meta.index for e in eps]) for name in self.info.features if is_image(name)},
        )

    def summary(self) -> dict[str, Any]:
        """Counts for ``ilkit info``: episodes, steps, sources, interfaces, success."""
        def count(attr: str) -> dict[str, int]:
            out: dict[str, int] = {}
            for m in self.episodes:
                out[getattr(m, attr)] = out.get(getattr(m, attr), 0) + 1
            return out

        known = [m.success for m in self.episodes if m.success is not None]
        return {
            "path": str(self.root),
            "env_id": self.info.env_id,
            "episodes": len(self.episodes),
            "steps": self.num_steps,
            "mean_length": self.num_steps / max(1, len(self.episodes)),
            "sources": count("source"),
            "interfaces": count("interface"),
            "success_rate": (sum(known) / len(known)) if known else None,
            "observation": self.info.obs.to_json(),
            "images": {k: f.to_json() for k, f in self.info.features.items() if is_image(k)},
            "action": self.info.action.to_json(),
            "problems": list(self.problems),
        }

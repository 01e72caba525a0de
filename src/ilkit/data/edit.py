"""Editing a dataset crash-safely: ``delete_episodes`` (``ilkit edit DIR --delete-episodes 3,7``).

An edit changes none of the dataset's files. It builds the edited dataset complete in a staging
directory beside it, checks it, and swaps the two directories::

    1. check every index (any mistake: a one-line error, nothing written)
    2. PARENT/.NAME.edit-PID-XXXX/   the kept episodes, renumbered 0..K-1, fsynced, opened and checked
    3. swap: renameat2(RENAME_EXCHANGE) exchanges the two names at once (Linux); where it cannot,
       NAME -> .NAME.edit-backup, then the staging directory -> NAME
    4. remove the old copy (now under the staging or the backup name)

A kill before 3 leaves the dataset as it was (and a staging directory to remove); a kill after it,
the edited one (and perhaps an old copy to remove). Between the fallback's two renames the original
is whole at ``.NAME.edit-backup``, and opening NAME says so. Throughout, the edit holds the lock that
appends take on meta/episodes.jsonl: a writer waits, then finds the new file and appends after the
kept episodes (``ilkit.data.dataset.open_locked_log``).
"""

from __future__ import annotations

import ctypes
import errno
import json
import logging
import os
import shutil
import sys
import tempfile
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ilkit.data.columns import write_episode_table
from ilkit.data.dataset import Dataset, _fsync_dir, edit_backup_path, open_locked_log
from ilkit.errors import IlkitError

log = logging.getLogger("ilkit")

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2
_KNOWN_META = ("info.json", "episodes.jsonl")


@dataclass
class EditReport:
    """What ``delete_episodes`` did."""

    kept: int
    """Episodes left, now numbered 0..kept-1 in their old order."""
    deleted: list[int]
    """The deleted episodes' old indices, ascending."""
    steps_before: int
    steps_after: int
    path: str
    swap: str
    """How the edited copy replaced the original: ``exchange`` (one atomic step) or ``rename`` (two)."""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def delete_episodes(root: str | Path, indices: Sequence[int]) -> EditReport:
    """Deletes episodes ``indices`` from the dataset at ``root``; the kept ones are renumbered 0..K-1 in
    their order, their data, metadata, tags and seeds otherwise unchanged, and files the dataset does
    not know are carried over as they are.

    Raises a one-line ``IlkitError`` naming the dataset and the value, with nothing changed, for: an
    empty list, a repeated index, an index out of range, every episode (remove the directory instead),
    a dataset with load problems (``Dataset.problems``), a backup left by an interrupted edit, another
    edit that ran while this one waited for the lock, or an edited copy that fails its check."""
    name = Path(root)
    root = name.resolve()  # the directory itself, where NAME is (or passes through) a symlink: the link stays
    if not (root / "meta" / "episodes.jsonl").is_file():  # (locking would create it): the error Dataset or _check gives
        _check(Dataset(name), indices, name)
    log_file, replaced = open_locked_log(root)
    with log_file:  # the append lock, held until the old copy is gone
        if replaced:  # a queued edit: the indices this one was given meant other episodes
            raise IlkitError(f"dataset {name} was edited by another process while this edit waited, so its episodes "
                             "were renumbered; look again (ilkit info) and rerun")
        ds = Dataset(name)  # read under the lock: no writer is halfway through an append
        chosen = _check(ds, indices, name)
        keep = [i for i in range(len(ds)) if i not in chosen]
        staging = Path(tempfile.mkdtemp(prefix=f".{root.name}.edit-{os.getpid()}-", dir=root.parent))
        try:
            _build(ds, keep, staging, name)
            _verify(ds, keep, staging, name)
            swap = _swap(root, staging)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        old = staging if swap == "exchange" else edit_backup_path(root)
        try:
            shutil.rmtree(old)
        except OSError as e:
            log.warning("dataset %s: edited, but the old copy at %s could not be removed (%s); remove it", name, old, e)
        _fsync_dir(root.parent)
    return EditReport(kept=len(keep), deleted=sorted(chosen), steps_before=ds.num_steps,
                      steps_after=sum(ds.episodes[i].length for i in keep), path=str(name), swap=swap)


def _check(ds: Dataset, indices: Sequence[int], name: Path) -> set[int]:
    """The indices to delete, as a set, once each is known to be right (errors name the dataset ``name``)."""
    where, n = f"dataset {name}", len(ds)
    if len(indices) == 0:
        raise IlkitError(f"{where}: no episodes to delete were given")
    seen: set[int] = set()
    for i in indices:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise IlkitError(f"{where}: episode index {i!r} is not an integer")
        if not 0 <= i < n:
            raise IlkitError(f"{where}: no episode {i} (it has {f'{n}: 0..{n - 1}' if n else 'none'}); nothing was deleted")
        if i in seen:
            raise IlkitError(f"{where}: episode {i} is listed twice; list each episode once")
        seen.add(int(i))
    if len(seen) == n:
        raise IlkitError(f"{where}: deleting all {n} episodes would leave no dataset; remove the directory instead")
    if ds.problems:
        more = f" (and {len(ds.problems) - 1} more)" if len(ds.problems) > 1 else ""
        raise IlkitError(f"{where}: fix this before editing (nothing was deleted): {ds.problems[0]}{more}")
    backup = edit_backup_path(ds.root)
    if backup.exists():
        raise IlkitError(f"{where}: {backup} is left by an interrupted edit; check the dataset (ilkit info), "
                         "then remove the backup")
    return seen


def _build(ds: Dataset, keep: list[int], staging: Path, name: Path) -> None:
    """Writes the edited dataset into the empty directory ``staging`` and fsyncs all of it."""
    root = ds.root
    shutil.copymode(root, staging)  # (mkdtemp makes it private)
    for sub in ("meta", "data"):
        (staging / sub).mkdir()
        shutil.copymode(root / sub, staging / sub)
    shutil.copy2(root / "meta" / "info.json", staging / "meta" / "info.json")
    new_of = {old: new for new, old in enumerate(keep)}
    crcs: dict[int, int] = {}  # the checksums of the files rewritten with their new index
    for old, new in new_of.items():
        src, dst = ds.episode_path(old), staging / "data" / ds.episode_path(new).name
        if old == new:
            shutil.copy2(src, dst)
            continue
        try:
            table = pq.read_table(src)
        except (pa.ArrowInvalid, OSError) as e:
            raise IlkitError(f"dataset {name} episode {old}: cannot read data/{src.name} ({e}); nothing was changed") from None
        if "episode_index" in table.column_names:
            at = table.column_names.index("episode_index")
            column = pa.array(np.full(table.num_rows, new, dtype=np.int64), type=table.schema.field(at).type)
            table = table.set_column(at, table.schema.field(at), column)
        sink = pa.BufferOutputStream()
        write_episode_table(table, sink, ds.info.features)
        dst.write_bytes(sink.getvalue().to_pybytes())
        crcs[new] = zlib.crc32(sink.getvalue())
        shutil.copymode(src, dst)
    lines = []
    for line in (root / "meta" / "episodes.jsonl").read_bytes().split(b"\n"):
        if not line.strip():
            continue
        obj = json.loads(line)
        if obj["index"] in new_of:  # the line as it was, but for its index
            new = new_of[obj["index"]]
            if new != obj["index"]:
                line = json.dumps({**obj, "index": new, **({"crc32": crcs[new]} if "crc32" in obj else {})},
                                  separators=(",", ":")).encode()
            lines.append(line)
    with open(staging / "meta" / "episodes.jsonl", "wb") as f:
        f.write(b"".join(line + b"\n" for line in lines))
    shutil.copymode(root / "meta" / "episodes.jsonl", staging / "meta" / "episodes.jsonl")
    known = {"meta": set(_KNOWN_META), "data": {ds.episode_path(i).name for i in range(len(ds))}}
    for entry in root.iterdir():  # files the dataset does not know, as they are
        if entry.name not in known:
            _copy(entry, staging / entry.name)
            continue
        for inner in (root / entry.name).iterdir():
            if inner.name not in known[entry.name]:
                _copy(inner, staging / entry.name / inner.name)
    _fsync_tree(staging)


def _copy(src: Path, dst: Path) -> None:
    if src.is_dir() and not src.is_symlink():
        shutil.copytree(src, dst, symlinks=True)
    else:
        shutil.copy2(src, dst, follow_symlinks=False)


def _fsync_tree(top: Path) -> None:
    """Every file and directory under ``top`` (``top`` too) on disk."""
    for here, _, files in os.walk(top):
        for name in files:
            path = os.path.join(here, name)
            if not os.path.islink(path):
                fd = os.open(path, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
        _fsync_dir(Path(here))


def _verify(ds: Dataset, keep: list[int], staging: Path, name: Path) -> None:
    """The staged copy opens as a dataset with exactly the kept episodes, or a one-line error."""
    def fail(what: str) -> IlkitError:
        return IlkitError(f"dataset {name}: the edited copy failed its check ({what}); nothing was changed")

    try:
        new = Dataset(staging)
    except IlkitError as e:
        raise fail(str(e)) from None
    if new.problems:
        raise fail(new.problems[0])
    want = [ds.episodes[i] for i in keep]
    if len(new) != len(want):
        raise fail(f"{len(new)} episodes, expected {len(want)}")
    for i, (got, old) in enumerate(zip(new.episodes, want)):
        if (got.length, got.seed, got.tags, got.success, got.source, got.interface) != (
                old.length, old.seed, old.tags, old.success, old.source, old.interface):
            raise fail(f"episode {i} (was {old.index}) has other metadata")
        path = new.episode_path(i)
        rows = pq.read_metadata(path).num_rows
        if rows != old.length:
            raise fail(f"episode {i} has {rows} rows, expected {old.length}")
        if "episode_index" in pq.read_schema(path).names:
            column = pq.read_table(path, columns=["episode_index"]).column(0).to_numpy()
            if not np.all(column == i):
                raise fail(f"episode {i}'s episode_index column is not {i}")


def _swap(root: Path, staging: Path) -> str:
    """Puts ``staging`` at ``root``'s name and the original at ``staging``'s (``exchange``), or, where the
    system cannot exchange, the original at the backup name (``rename``)."""
    if _exchange(root, staging):
        return "exchange"
    backup = edit_backup_path(root)
    os.rename(root, backup)
    try:
        os.rename(staging, root)
    except BaseException:
        os.rename(backup, root)
        raise
    return "rename"


def _exchange(a: Path, b: Path) -> bool:
    """Exchanges the names ``a`` and ``b`` in one step (Linux ``renameat2``); False where that is not
    available (another system, an old C library, a filesystem without it)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    renameat2.restype = ctypes.c_int
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.EPERM, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a))

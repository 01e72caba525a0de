"""One writer at a time: advisory locks that a folder's writer holds while it works (``holding``), and
that a dataset's appends take one at a time (``lock_file``).

A DAgger run directory, or a bench's per-seed folder, is written by one process. A second process on
the same folder (a second ``ilkit dagger --resume`` on it, or a pool worker left running by a killed
bench) would interleave its rounds and rows with the first's. ``holding(path, what)`` takes an
exclusive ``flock`` on ``PATH/.lock``, or stops at once with a one-line error that names the holder's
pid. The kernel drops the lock when its process dies, so a kill leaves nothing to clean up. Within one
process the lock is re-entrant (a bench job holds its seed folder while the DAgger runs inside it hold
theirs, and its BC rows are written under the same folder's lock). Where ``fcntl`` is missing
(Windows) it does nothing.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import IO, Iterator

from ilkit.errors import IlkitError

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None  # type: ignore[assignment]

LOCK_FILE = ".lock"
_held: dict[Path, list[int]] = {}  # folder -> [file descriptor, depth], the locks this process holds


@contextlib.contextmanager
def holding(path: str | Path, what: str) -> Iterator[None]:
    """Holds ``path``'s writer lock for the block (creating ``path`` if missing); ``what`` names the
    folder in the error, e.g. ``"DAgger run"``."""
    root = Path(path).resolve()
    if fcntl is None:
        yield
        return
    if root in _held:
        _held[root][1] += 1
        try:
            yield
        finally:
            _held[root][1] -= 1
        return
    root.mkdir(parents=True, exist_ok=True)
    fd = os.open(root / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 32).decode(errors="replace").strip() or "unknown"
        os.close(fd)
        raise IlkitError(f"{what} {root} is in use by another process (pid {holder}); wait for it to end or stop it, "
                         "then run this again") from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _held[root] = [fd, 1]
    try:
        yield
    finally:
        _held[root][1] -= 1
        if _held[root][1] == 0:
            del _held[root]
            os.close(fd)  # closing the descriptor releases the flock


def lock_file(f: IO[bytes]) -> None:
    """Blocks until this process holds an exclusive ``flock`` on the open file ``f`` (released when ``f``
    closes): a dataset's appends, one at a time across processes. Where ``fcntl`` is missing, nothing."""
    if fcntl is not None:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)

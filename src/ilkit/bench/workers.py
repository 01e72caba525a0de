"""Running a bench's independent calls side by side: ``in_workers`` spreads them over spawned processes
that end with the bench (a kill of the bench alone would otherwise leave its workers running)."""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable


def in_workers(fn: Callable[..., Any], calls: list[tuple], jobs: int) -> list[Any]:
    """``[fn(*args) for args in calls]``, spread over up to ``jobs`` fresh (spawned) processes when jobs > 1.

    Every call seeds itself from its arguments, so the results are those of the serial loop. The workers
    import the calling script, so a script that asks for jobs > 1 runs from ``if __name__ == "__main__":``.
    On Linux a worker ends when the bench process does (a kill of the bench alone would leave its workers
    running their jobs, and taking the ones still queued)."""
    if jobs <= 1 or len(calls) <= 1:
        return [fn(*args) for args in calls]
    with ProcessPoolExecutor(max_workers=min(jobs, len(calls)), mp_context=multiprocessing.get_context("spawn"),
                             initializer=end_with_parent, initargs=(os.getpid(),)) as pool:
        return list(pool.map(fn, *zip(*calls)))


def end_with_parent(parent: int) -> None:
    """Pool worker initializer: asks Linux for SIGTERM when the process that spawned this one dies
    (``PR_SET_PDEATHSIG``), and ends at once if it has died already. Elsewhere it does nothing."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    if os.getppid() != parent:
        os._exit(1)

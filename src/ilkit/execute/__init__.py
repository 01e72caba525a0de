"""Chunk executors and the controller that batches policy queries."""

import logging
from typing import Any

from ilkit.execute.controller import Controller
from ilkit.execute.delay import Async, Delayed, Rtc, Skip, Wait
from ilkit.execute.executors import Blend, Executor, Receding, TemporalEnsemble, make_executor

__all__ = ["Async", "Blend", "Controller", "Delayed", "Executor", "Receding", "Rtc", "Skip", "TemporalEnsemble", "Wait",
           "make_executor"]


def __getattr__(name: str) -> Any:
    """``Ensemble``, the old name of ``TemporalEnsemble``, for one release (with a one-line warning)."""
    if name == "Ensemble":
        logging.getLogger("ilkit").warning("ilkit.execute.Ensemble is deprecated: use ilkit.execute.TemporalEnsemble")
        return TemporalEnsemble
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

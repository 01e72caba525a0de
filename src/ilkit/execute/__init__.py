"""Chunk executors, the controller that batches policy queries, and the episode runner."""

from ilkit.execute.controller import Controller
from ilkit.execute.executors import Blend, Ensemble, Executor, Receding, make_executor

__all__ = ["Blend", "Controller", "Ensemble", "Executor", "Receding", "make_executor"]

"""Executors: the one place where predicted action chunks become per-step actions.

A policy predicts a chunk a[t..t+k-1] from the observations up to t. An executor decides when to ask
for a new chunk and which action the env gets at each step. Timing for k = 4::

    step            t0   t1   t2   t3   t4   t5   t6   t7
    open-loop       Q    .    .    .    Q    .    .    .      Q = query the policy, . = use the queue
    receding:2      Q    .    Q    .    Q    .    Q    .
    ensemble:m      Q    Q    Q    Q    Q    Q    Q    Q      action(t) = weighted mean of all chunks covering t
    blend:2         Q    .    Q~   .    Q~   .    Q~   .      ~ = cross-fade old remainder -> new chunk

Specs: ``open-loop``, ``receding:M`` (1 <= M <= k), ``ensemble:m`` (m >= 0; ACT uses 0.01), ``blend:M``.
Discrete actions under ``ensemble`` are a weighted vote (the choice with the largest total weight wins;
ties go to the newest prediction's choice); under ``blend`` they switch to the new chunk at mid-overlap.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ilkit.errors import IlkitError


class Executor:
    """Per-env state machine: ``needs_query`` -> ``push(chunk)`` -> ``pop()`` once per env step."""

    def __init__(self, chunk: int, discrete: bool = False) -> None:
        self.chunk = chunk
        self.discrete = discrete
        self.reset()

    def reset(self) -> None:
        """Forgets every stored prediction (call between episodes)."""
        self.t = 0

    def needs_query(self) -> bool:
        raise NotImplementedError

    def push(self, chunk: np.ndarray) -> None:
        """Stores a chunk (k, Da) predicted at the current step."""
        raise NotImplementedError

    def pop(self) -> np.ndarray:
        """The action (Da,) for the current step; advances time by one."""
        raise NotImplementedError

    def _check(self, chunk: np.ndarray) -> np.ndarray:
        chunk = np.asarray(chunk)
        if chunk.ndim != 2 or len(chunk) != self.chunk:
            raise IlkitError(f"executor expected a chunk of shape ({self.chunk}, Da), got {chunk.shape}")
        return chunk


class Receding(Executor):
    """Executes the first M actions of each chunk, then queries again. M = k is open loop."""

    def __init__(self, chunk: int, steps: int, discrete: bool = False) -> None:
        if not 1 <= steps <= chunk:
            raise IlkitError(f"receding:{steps} needs 1 <= M <= chunk ({chunk})")
        self.steps = steps
        super().__init__(chunk, discrete)

    def reset(self) -> None:
        super().reset()
        self.queue: deque[np.ndarray] = deque()

    def needs_query(self) -> bool:
        return not self.queue

    def push(self, chunk: np.ndarray) -> None:
        self.queue = deque(self._check(chunk)[: self.steps])

    def pop(self) -> np.ndarray:
        if not self.queue:
            raise IlkitError("executor has no action queued: push a chunk first (needs_query() was True)")
        self.t += 1
        return self.queue.popleft()


class Ensemble(Executor):
    """Temporal ensembling (ACT): query every step, average every stored prediction for the current step.

    Weights w_i = exp(-m * i), i = 0 for the oldest prediction still covering the step, normalized to 1.
    """

    def __init__(self, chunk: int, m: float, discrete: bool = False) -> None:
        if m < 0:
            raise IlkitError(f"ensemble:{m} needs m >= 0")
        self.m = m
        super().__init__(chunk, discrete)

    def reset(self) -> None:
        super().reset()
        self.predictions: deque[tuple[int, np.ndarray]] = deque()  # (step predicted at, chunk), oldest first

    def needs_query(self) -> bool:
        return True

    def push(self, chunk: np.ndarray) -> None:
        self.predictions.append((self.t, self._check(chunk)))

    def weights(self, n: int) -> np.ndarray:
        """Normalized weights for n predictions, oldest first."""
        w = np.exp(-self.m * np.arange(n))
        return w / w.sum()

    def pop(self) -> np.ndarray:
        while self.predictions and self.predictions[0][0] + self.chunk <= self.t:
            self.predictions.popleft()  # expired: no longer covers the current step
        if not self.predictions:
            raise IlkitError("executor has no prediction covering this step: push a chunk first")
        actions = np.stack([c[self.t - t0] for t0, c in self.predictions])  # (n, Da), oldest first
        w = self.weights(len(actions))
        self.t += 1
        if self.discrete:
            return _weighted_vote(actions, w)
        return (w[:, None] * actions).sum(0).astype(actions.dtype)


class Blend(Executor):
    """Replans every M steps and cross-fades linearly from the old chunk's remainder to the new chunk.

    With overlap L = k - M, the j-th queued action after a replan is (1 - j/L) old[j] + (j/L) new[j] for
    j < L, then new[j]: the first equals the old chunk's action, the L-th the new chunk's.
    """

    def __init__(self, chunk: int, steps: int, discrete: bool = False) -> None:
        if not 1 <= steps <= chunk:
            raise IlkitError(f"blend:{steps} needs 1 <= M <= chunk ({chunk})")
        self.steps = steps
        super().__init__(chunk, discrete)

    def reset(self) -> None:
        super().reset()
        self.current: np.ndarray | None = None  # the chunk being executed
        self.offset = 0  # position in it

    def needs_query(self) -> bool:
        return self.current is None or self.offset >= self.steps

    def push(self, chunk: np.ndarray) -> None:
        new = self._check(chunk).copy()
        if self.current is not None:
            old = self.current[self.offset:]  # remaining actions of the old chunk, aligned with new[0:]
            overlap = len(old)
            for j in range(overlap):
                w = j / overlap
                if self.discrete:
                    new[j] = old[j] if w < 0.5 else new[j]
                else:
                    new[j] = (1 - w) * old[j] + w * new[j]
        self.current, self.offset = new, 0

    def pop(self) -> np.ndarray:
        if self.current is None or self.offset >= len(self.current):
            raise IlkitError("executor has no action queued: push a chunk first")
        action = self.current[self.offset]
        self.offset += 1
        self.t += 1
        return action


def _weighted_vote(actions: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """actions (n, Da) ints -> (Da,): per dimension, the value with the largest total weight."""
    out = np.empty(actions.shape[1], dtype=actions.dtype)
    for d in range(actions.shape[1]):
        totals: dict[int, float] = {}
        for a, w in zip(actions[:, d], weights):
            totals[int(a)] = totals.get(int(a), 0.0) + float(w)
        best = max(totals.values())
        # ties go to the newest prediction's choice among the tied ones
        out[d] = next(int(a) for a in actions[::-1, d] if np.isclose(totals[int(a)], best))
    return out


def make_executor(spec: str, chunk: int, discrete: bool = False) -> Executor:
    """Parses an executor spec (see module docstring) for chunk length ``chunk``."""
    name, _, arg = spec.partition(":")
    try:
        if name == "open-loop" and not arg:
            return Receding(chunk, chunk, discrete)
        if name == "receding":
            return Receding(chunk, int(arg) if arg else 1, discrete)
        if name == "ensemble":
            return Ensemble(chunk, float(arg) if arg else 0.01, discrete)
        if name == "blend":
            return Blend(chunk, int(arg) if arg else max(1, chunk // 2), discrete)
    except ValueError:
        raise IlkitError(f"executor {spec!r}: {arg!r} is not a number") from None
    raise IlkitError(f"unknown executor {spec!r}: use open-loop, receding:M, ensemble:m or blend:M")

"""Executors: the one place where predicted action chunks become per-step actions.

A policy predicts a chunk a[t..t+k-1] from the observations up to t. An executor decides when to ask
for a new chunk and which action the env gets at each step. Timing for k = 4::

    step            t0   t1   t2   t3   t4   t5   t6   t7
    open-loop       Q    .    .    .    Q    .    .    .      Q = query the policy, . = use the queue
    receding:2      Q    .    Q    .    Q    .    Q    .
    temporal:m      Q    Q    Q    Q    Q    Q    Q    Q      action(t) = weighted mean of all chunks covering t
    blend:2         Q    .    Q~   .    Q~   .    Q~   .      ~ = cross-fade old remainder -> new chunk

Specs: ``open-loop``, ``receding:M`` (1 <= M <= k), ``temporal:m`` (finite m >= 0; ACT uses 0.01),
``blend:M`` (1 <= M <= k). In each spec ``M`` may be written ``k/2`` (= max(1, k // 2)) or ``k``. Bare
names take defaults: ``receding`` = ``receding:1``, ``temporal`` = ``temporal:0.01``, ``blend`` = ``blend:k/2``.
``ensemble:m`` (and bare ``ensemble``) is the old name of ``temporal:m``: it still works, with a one-line
deprecation warning (once per process), and goes away in the next release.

Under an inference delay (``ilkit eval --inference-delay D``, D > 0) only the executors of
``ilkit.execute.delay`` apply: ``wait:M``, ``skip:M``, ``async:M`` and ``rtc:M`` (bare names: M = k/2).

Temporal-ensemble weights follow ACT's temporal ensembling: the n predictions covering step t, oldest
first, get w_i = exp(-m * i) with i = 0 for the OLDEST, normalized to sum to 1. With m > 0 the older
plans dominate (consistency); m = 0 is a plain mean. At the first steps of an episode fewer chunks
cover t (one at t = 0), and the weights are normalized over those that do.

Discrete actions (integer choices, one per action dimension):

- ``temporal``: a weighted vote. Per dimension, each stored prediction for step t votes for its choice
  with its weight w_i; the choice with the largest total weight wins. Ties go to the tied choice of the
  newest prediction. (Averaging choice indices would invent an in-between choice nobody predicted.)
- ``blend``: there is no in-between choice, so the cross-fade is a hard switch: overlap steps whose
  blend weight is < 1/2 keep the old chunk's choice, the rest take the new chunk's.
"""

from __future__ import annotations

import logging
import math
from collections import deque

import numpy as np

from ilkit.errors import IlkitError

log = logging.getLogger("ilkit")


class Executor:
    """Per-env state machine: ``needs_query`` -> ``push(chunk)`` -> ``pop()`` once per env step."""

    spec: str = ""

    def __init__(self, chunk: int, discrete: bool = False) -> None:
        if chunk < 1:
            raise IlkitError(f"executor needs chunk >= 1, got {chunk}")
        self.chunk = chunk
        self.discrete = discrete
        self.reset()

    def reset(self) -> None:
        """Forgets every stored prediction (call between episodes)."""
        self.t = 0  # env steps popped since reset
        self._pushed_at = -1  # step of the last push (one push per step at most)

    def needs_query(self) -> bool:
        """True when the next ``pop`` needs a fresh chunk pushed first."""
        raise NotImplementedError

    def push(self, chunk: np.ndarray) -> None:
        """Stores a chunk (k, Da) predicted at the current step."""
        raise NotImplementedError

    def pop(self) -> np.ndarray:
        """The action (Da,) for the current step; advances time by one."""
        raise NotImplementedError

    def frozen(self) -> np.ndarray | None:
        """The actions (D, Da) the next chunk must start with (``rtc`` under a delay); None: no constraint."""
        return None

    def _check(self, chunk: np.ndarray) -> np.ndarray:
        chunk = np.asarray(chunk)
        if chunk.ndim != 2 or len(chunk) != self.chunk:
            raise IlkitError(f"executor {self.spec} expected a chunk of shape ({self.chunk}, Da), got {chunk.shape}")
        if self._pushed_at == self.t:
            # A second chunk for the same step would be counted twice by the temporal ensemble, or silently
            # replace the first elsewhere: both are caller bugs.
            raise IlkitError(f"executor {self.spec}: a chunk was already pushed at step {self.t}; pop() first")
        self._pushed_at = self.t
        return chunk


class Receding(Executor):
    """Executes the first M actions of each chunk, then queries again. M = k is open loop."""

    def __init__(self, chunk: int, steps: int, discrete: bool = False) -> None:
        if not 1 <= steps <= chunk:
            raise IlkitError(f"receding:{steps} needs 1 <= M <= chunk ({chunk})")
        self.steps = steps
        self.spec = "open-loop" if steps == chunk else f"receding:{steps}"
        super().__init__(chunk, discrete)

    def reset(self) -> None:
        super().reset()
        self.queue: deque[np.ndarray] = deque()

    def needs_query(self) -> bool:
        return not self.queue

    def push(self, chunk: np.ndarray) -> None:
        self.queue = deque(self._check(chunk)[: self.steps].copy())

    def pop(self) -> np.ndarray:
        if not self.queue:
            raise IlkitError(f"executor {self.spec} has no action queued: push a chunk first (needs_query() was True)")
        self.t += 1
        return self.queue.popleft()


class TemporalEnsemble(Executor):
    """Temporal ensembling (ACT): query every step, average every stored prediction for the current step.

    Weights w_i = exp(-m * i), i = 0 for the oldest prediction still covering the step, normalized to 1.
    """

    def __init__(self, chunk: int, m: float, discrete: bool = False) -> None:
        if not (math.isfinite(m) and m >= 0):
            raise IlkitError(f"temporal:{m} needs a finite m >= 0 (ACT uses 0.01)")
        self.m = m
        self.spec = f"temporal:{m:g}"
        super().__init__(chunk, discrete)

    def reset(self) -> None:
        super().reset()
        self.predictions: deque[tuple[int, np.ndarray]] = deque()  # (step predicted at, chunk), oldest first

    def needs_query(self) -> bool:
        return True

    def push(self, chunk: np.ndarray) -> None:
        self.predictions.append((self.t, self._check(chunk).copy()))

    def weights(self, n: int) -> np.ndarray:
        """Normalized weights (n,) for n predictions ordered oldest first: w_i ∝ exp(-m * i)."""
        w = np.exp(-self.m * np.arange(n))
        return w / w.sum()

    def covering(self) -> np.ndarray:
        """Every stored prediction for the current step, oldest first: (n, Da)."""
        while self.predictions and self.predictions[0][0] + self.chunk <= self.t:
            self.predictions.popleft()  # expired: no longer covers the current step
        return np.stack([c[self.t - t0] for t0, c in self.predictions]) if self.predictions else np.empty((0, 0))

    def pop(self) -> np.ndarray:
        actions = self.covering()  # (n, Da), oldest first
        if not len(actions):
            raise IlkitError(f"executor {self.spec} has no prediction covering step {self.t}: push a chunk first")
        w = self.weights(len(actions))
        self.t += 1
        if self.discrete:
            return weighted_vote(actions, w)
        return (w[:, None] * actions).sum(0).astype(actions.dtype)


class Blend(Executor):
    """Replans every M steps and cross-fades linearly from the old chunk's remainder to the new chunk.

    After a replan the old chunk has L = k - M actions left, aligned with new[0..L-1]. Over that overlap
    the executed action is (1 - w_j) old[j] + w_j new[j] with w_j = j / (L - 1) (w_0 = 0 when L = 1): the
    first overlap step equals the old chunk's action and the last equals the new chunk's; after the
    overlap the new chunk runs alone. M = k has no overlap and is open loop.
    """

    def __init__(self, chunk: int, steps: int, discrete: bool = False) -> None:
        if not 1 <= steps <= chunk:
            raise IlkitError(f"blend:{steps} needs 1 <= M <= chunk ({chunk})")
        self.steps = steps
        self.spec = f"blend:{steps}"
        super().__init__(chunk, discrete)

    def reset(self) -> None:
        super().reset()
        self.current: np.ndarray | None = None  # the (blended) chunk being executed
        self.offset = 0  # position in it

    def needs_query(self) -> bool:
        return self.current is None or self.offset >= self.steps

    @staticmethod
    def ramp(overlap: int) -> np.ndarray:
        """Blend weights of the new chunk over an overlap of ``overlap`` steps: 0 ... 1."""
        return np.linspace(0.0, 1.0, overlap) if overlap > 1 else np.zeros(overlap)

    def push(self, chunk: np.ndarray) -> None:
        new = self._check(chunk).copy()
        if self.current is not None:
            old = self.current[self.offset:]  # remaining actions of the old chunk, aligned with new[0:]
            w = self.ramp(len(old))[:, None]  # (L, 1)
            if self.discrete:
                new[: len(old)] = np.where(w < 0.5, old, new[: len(old)])
            else:
                new[: len(old)] = (1 - w) * old + w * new[: len(old)]
        self.current, self.offset = new, 0

    def pop(self) -> np.ndarray:
        if self.current is None or self.offset >= self.steps:
            raise IlkitError(f"executor {self.spec} has no action queued: push a chunk first")
        action = self.current[self.offset]
        self.offset += 1
        self.t += 1
        return action


def weighted_vote(actions: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """actions (n, Da) ints, weights (n,) oldest first -> (Da,): per dimension the choice with most weight."""
    out = np.empty(actions.shape[1], dtype=actions.dtype)
    for d in range(actions.shape[1]):
        totals: dict[int, float] = {}
        for a, w in zip(actions[:, d], weights):
            totals[int(a)] = totals.get(int(a), 0.0) + float(w)
        best = max(totals.values())
        # ties go to the newest prediction's choice among the tied ones
        out[d] = next(int(a) for a in actions[::-1, d] if np.isclose(totals[int(a)], best))
    return out


def _steps_arg(arg: str, chunk: int, spec: str) -> int:
    """Parses M in ``receding:M`` / ``blend:M``: an integer, ``k`` or ``k/2``."""
    if arg == "k":
        return chunk
    if arg == "k/2":
        return max(1, chunk // 2)
    try:
        return int(arg)
    except ValueError:
        raise IlkitError(f"executor {spec!r}: {arg!r} is not an integer (or k, k/2)") from None


DEPRECATED = {"ensemble": "temporal"}
"""Old executor names -> their new ones (kept for one release)."""
_warned: set[str] = set()


def warn_deprecated(old: str, new: str) -> None:
    """One line on the ``ilkit`` logger, once per process per old spelling: ``old`` is deprecated, use ``new``."""
    if old not in _warned:
        _warned.add(old)
        log.warning("executor %r is deprecated (it is removed in the next release): use %r", old, new)


def make_executor(spec: str, chunk: int, discrete: bool = False, delay: int = 0) -> Executor:
    """Parses an executor spec (see module docstring) for chunk length ``chunk`` and an inference delay of
    ``delay`` env steps (0: none; > 0 needs one of ``ilkit.execute.delay.NAMES``)."""
    from ilkit.execute.delay import NAMES, make_delayed

    name, _, arg = spec.strip().partition(":")
    if name in NAMES:
        return make_delayed(name, _steps_arg(arg, chunk, spec) if arg else max(1, chunk // 2), chunk, delay, discrete)
    if delay:
        if name in ("open-loop", "receding", "blend", "temporal", *DEPRECATED):
            raise IlkitError(f"executor {spec!r} does not model an inference delay: with --inference-delay {delay} "
                             f"use {', '.join(NAMES[:-1])} or {NAMES[-1]}")
    if name == "open-loop" and not arg:
        return Receding(chunk, chunk, discrete)
    if name == "receding":
        return Receding(chunk, _steps_arg(arg, chunk, spec) if arg else 1, discrete)
    if name == "blend":
        return Blend(chunk, _steps_arg(arg, chunk, spec) if arg else max(1, chunk // 2), discrete)
    if name in DEPRECATED:
        warn_deprecated(spec, DEPRECATED[name] + (f":{arg}" if arg else ""))
        name = DEPRECATED[name]
    if name == "temporal":
        try:
            m = float(arg) if arg else 0.01
        except ValueError:
            raise IlkitError(f"executor {spec!r}: {arg!r} is not a number") from None
        return TemporalEnsemble(chunk, m, discrete)
    raise IlkitError(f"unknown executor {spec!r}: use open-loop, receding:M, temporal:m or blend:M "
                     "(under an inference delay: wait:M, skip:M, async:M or rtc:M)")

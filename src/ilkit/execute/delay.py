"""Executors under an inference delay: the env keeps stepping while the next chunk is computed.

The delay model (simulated and deterministic, ``ilkit eval --inference-delay D``): a query issued at
step t is conditioned on the observation at t and returns its chunk c[0..k-1] (planned for steps
t..t+k-1) only at step t + D. During those D steps the env gets what the executor already holds: the
old chunk's next actions, and, if the old chunk runs out, its last action repeated (*hold*: a position
target stays put, a velocity keeps its value). When the chunk arrives its first D actions are stale:
their steps have already been executed. The first chunk of an episode is waited for (the episode
starts when it arrives), so it has no stale actions.

Every executor here replans every M steps (``name:M``, 0 <= D <= M <= k and D < k; M may be ``k`` or ``k/2``,
the default): it queries D steps before the switch, so the new chunk takes over at steps M, 2M, 3M, ...
whatever D is. Timing for k = 8, M = 4, D = 2 (Q = query, ^ = the chunk it asked for arrives)::

    step    0      1      2      3      4      5      6      7      8
    query   Q             Q             ^             Q             ^      Q = query, ^ = its chunk arrives
    wait    c0[0]  c0[1]  c0[2]  c0[3]  c1[0]  c1[1]  c1[2]  c1[3]  c2[0]  runs c[0..]: stale by D steps
    skip    c0[0]  c0[1]  c0[2]  c0[3]  c1[2]  c1[3]  c1[4]  c1[5]  c2[2]  runs c[D..]: planned for now
    async   c0[0]  c0[1]  c0[2]  c0[3]  b1[2]  b1[3]  b1[4]  b1[5]  b2[2]  b1[j] = 0.3 c0[j+2] + 0.7 c1[j]
    rtc     c0[0]  c0[1]  c0[2]  c0[3]  c1[2]  c1[3]  c1[4]  c1[5]  c2[2]  c1 sampled with c1[0..1] = c0[2..3]

- ``wait:M``: the naive baseline. It acts on the old chunk until the new one arrives, then runs the
  new chunk from its first action, i.e. D steps late.
- ``skip:M``: the same, but the new chunk starts at its action for the current step, c[D] (LeRobot's
  ``latest_only`` aggregation).
- ``async:M``: LeRobot's asynchronous inference with its default ``weighted_average`` aggregation:
  stale actions are dropped, and for every step both chunks cover, the action is 0.3 old + 0.7 new;
  the new chunk alone after that. Discrete actions take the new chunk's choice (it has the larger weight).
- ``rtc:M``: real-time chunking (Black et al., 2025) for flow and diffusion heads. At query time the D
  actions that will execute during the delay are known (``frozen``): the new chunk is sampled with its
  first D steps fixed to them (inpainting, ``ilkit.policies.heads.flow``/``diffusion``), so it continues
  from what the env is executing; it takes over at c[D]. Heads without a sampler are refused.

With D = 0: ``wait:M`` and ``skip:M`` and ``rtc:M`` are ``receding:M``; ``async:M`` is LeRobot's
aggregation with no latency (the new chunk blends 0.3 / 0.7 with the old chunk's remaining actions).
"""

from __future__ import annotations

from typing import Any, ClassVar, Sequence

import numpy as np
import torch

from ilkit.data.schema import ACTION
from ilkit.errors import IlkitError
from ilkit.execute.executors import Executor

NAMES = ("wait", "skip", "async", "rtc")
"""The executor names that model an inference delay."""


class Delayed(Executor):
    """Replans every ``steps`` = M steps with a query issued ``delay`` = D steps before each switch.

    ``push`` at a query stores the chunk; it takes over at the ``pop`` D steps later (at once when D = 0
    or when the executor holds no chunk yet). ``switches`` lists the steps at which a chunk took over.
    """

    name: ClassVar[str] = ""
    from_stale: ClassVar[bool] = False
    """True: a new chunk starts at c[0] (stale by D steps); False: at c[D], its action for the arrival step."""

    def __init__(self, chunk: int, steps: int, delay: int = 0, discrete: bool = False) -> None:
        if not 1 <= steps <= chunk:
            raise IlkitError(f"{self.name}:{steps} needs 1 <= M <= chunk ({chunk})")
        if not 0 <= delay < chunk:
            raise IlkitError(f"--inference-delay {delay} with chunk {chunk}: needs 0 <= D < chunk "
                             "(a chunk's first D actions are stale when it arrives)")
        if delay > steps:
            raise IlkitError(f"{self.name}:{steps} with --inference-delay {delay}: needs D <= M (a query is in flight "
                             f"for D steps, so chunks switch at most every D steps): use {self.name}:{delay} or more")
        self.steps, self.delay = steps, delay
        self.spec = f"{self.name}:{steps}"
        super().__init__(chunk, discrete)

    def reset(self) -> None:
        super().reset()
        self.current: np.ndarray | None = None  # (k, Da) the chunk being executed
        self.offset = 0  # index in ``current`` of this step's action; past the end: hold current[-1]
        self.query_at = 0  # offset at which the next query goes out
        self.pending: tuple[int, np.ndarray] | None = None  # (arrival step, chunk) of the query in flight
        self.switches: list[int] = []

    def needs_query(self) -> bool:
        self._arrive()
        return self.pending is None and (self.current is None or self.offset >= self.query_at)

    def planned(self, n: int) -> np.ndarray:
        """The actions the next ``n`` pops will return if no chunk takes over meanwhile: (n, Da)."""
        self._arrive()
        assert self.current is not None, "planned() needs a chunk"
        return self.current[np.minimum(np.arange(self.offset, self.offset + n), self.chunk - 1)]

    def push(self, chunk: np.ndarray) -> None:
        new = self._check(chunk).copy()
        if self.current is None:
            self._take(new)
            self._pushed_at = -1  # it was waited for: with D = M the next query goes out at this same step
        elif self.delay == 0:
            self._take(new)
        else:
            self.pending = (self.t + self.delay, new)

    def merge(self, new: np.ndarray) -> np.ndarray:
        """The chunk to execute when ``new`` arrives (``current`` and ``offset`` still the old chunk's)."""
        return new

    def _take(self, new: np.ndarray) -> None:
        if self.current is None:  # the episode's first chunk was waited for: nothing in it is stale
            self.current, self.offset = new, 0
        else:
            self.current, self.offset = self.merge(new), 0 if self.from_stale else self.delay
        self.query_at = self.offset + self.steps - self.delay
        self.switches.append(self.t)

    def _arrive(self) -> None:
        """Lets the chunk in flight take over once its D steps have passed (before this step's query and action)."""
        if self.pending is not None and self.pending[0] == self.t:
            chunk, self.pending = self.pending[1], None
            self._take(chunk)

    def pop(self) -> np.ndarray:
        self._arrive()
        if self.current is None:
            raise IlkitError(f"executor {self.spec} has no chunk: push one first (needs_query() was True)")
        action = self.current[min(self.offset, self.chunk - 1)]
        self.offset += 1
        self.t += 1
        return action


class Wait(Delayed):
    """The naive baseline: the new chunk runs from its first action, D steps late."""

    name = "wait"
    from_stale = True


class Skip(Delayed):
    """The new chunk starts at its action for the arrival step, c[D]; the stale ones are dropped."""

    name = "skip"


class Async(Delayed):
    """LeRobot's async inference: 0.3 old + 0.7 new wherever both chunks plan the same step."""

    name = "async"
    OLD, NEW = 0.3, 0.7
    """LeRobot's ``weighted_average`` aggregation (``async_inference/configs.py``)."""

    def merge(self, new: np.ndarray) -> np.ndarray:
        assert self.current is not None
        if self.discrete:  # a weighted vote of the two: the new chunk's 0.7 always wins
            return new
        out = new.copy()
        overlap = max(0, min(self.chunk - self.delay, self.chunk - self.offset))  # steps planned by both chunks
        old = self.current[self.offset:self.offset + overlap]  # the old chunk's actions for the arrival step on
        out[self.delay:self.delay + overlap] = self.OLD * old + self.NEW * new[self.delay:self.delay + overlap]
        return out


class Rtc(Delayed):
    """Real-time chunking: the next chunk is sampled with its first D steps frozen to ``frozen()``."""

    name = "rtc"

    def frozen(self) -> np.ndarray | None:
        """The D actions the env gets while a query issued now is computed, (D, Da); None for the first chunk."""
        return None if self.current is None else self.planned(self.delay)


CLASSES: dict[str, type[Delayed]] = {"wait": Wait, "skip": Skip, "async": Async, "rtc": Rtc}


def make_delayed(name: str, steps: int, chunk: int, delay: int, discrete: bool = False) -> Delayed:
    """``name:steps`` (one of ``NAMES``) for chunk length ``chunk`` under an inference delay of ``delay`` steps."""
    return CLASSES[name](chunk, steps, delay, discrete)


def check_inpainting(policy: Any) -> None:
    """One-line IlkitError unless ``policy`` can sample a chunk with some steps frozen (``rtc``)."""
    head = getattr(policy, "head", None)
    if not hasattr(head, "inpaint") or getattr(policy.config, "discrete", False):
        what = f"policy {head.name!r}" if head is not None else f"an {type(policy).__name__.lower()}"
        raise IlkitError(f"executor rtc inpaints frozen actions into a flow or diffusion sampler; {what} has none: "
                         "use wait, skip or async")


@torch.no_grad()
def inpaint_chunk(policy: Any, obs: Any, frozen: Sequence[np.ndarray | None], generator: torch.Generator | None = None) -> np.ndarray:
    """Raw obs history (b, n_obs, ...) and per row the raw actions (D_r, Da) its chunk must start with (None:
    free) -> raw chunks (b, k, Da) whose first D_r steps equal ``frozen`` exactly, the rest sampled given them."""
    cfg = policy.config
    b, k = len(frozen), cfg.chunk
    known = np.zeros((b, k, cfg.action_dim), dtype=np.float32)
    mask = np.zeros((b, k), dtype=bool)
    for r, f in enumerate(frozen):
        if f is not None:
            known[r, :len(f)], mask[r, :len(f)] = f, True
    z = policy.normalizer.normalize(ACTION, torch.from_numpy(known))
    out = policy.head.inpaint(policy.encode(obs), z, torch.from_numpy(mask), generator)  # (b, k, Da) normalized
    chunk = policy.normalizer.unnormalize(ACTION, out).cpu().numpy()
    # The head keeps the frozen steps exactly in normalized units; undoing the normalization may round them.
    return np.where(mask[..., None], known, chunk)

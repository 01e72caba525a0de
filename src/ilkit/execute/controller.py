"""Controller: a policy driving B envs, with one observation history and one executor per env."""

from __future__ import annotations

import time
from collections import deque
from typing import Any

import numpy as np
import torch

from ilkit.data.schema import OBS
from ilkit.envs.spaces import feature_name
from ilkit.errors import IlkitError
from ilkit.execute.delay import Rtc, check_inpainting, inpaint_chunk
from ilkit.execute.executors import Executor, make_executor


class Controller:
    """Turns a chunk policy into per-step actions for ``num_envs`` envs, batching the policy queries.

    The observation history keeps the last ``n_obs`` observations; right after a reset it is filled by
    repeating the first observation (as the training windows pad the start of an episode). Chunks from
    ``policy.predict_action_chunk`` go only to the executors: this is the one road from chunks to actions.

    ``delay`` > 0 simulates an inference delay of that many env steps (``ilkit.execute.delay``): the
    executors hold each chunk back until D steps after its query. When an executor freezes the start of
    the next chunk (``rtc``), the chunk is sampled by ``inpaint_chunk`` with those steps fixed.
    """

    def __init__(self, policy, num_envs: int = 1, execute: str | None = None, seed: int | None = None,
                 delay: int = 0) -> None:
        self.policy = policy
        cfg = policy.config
        self.execute = execute or cfg.execute
        self.num_envs = num_envs
        self.delay = delay
        self.executors: list[Executor] = [make_executor(self.execute, cfg.chunk, cfg.discrete, delay) for _ in range(num_envs)]
        if isinstance(self.executors[0], Rtc):
            check_inpainting(policy)
        self.histories: list[deque[dict[str, np.ndarray]]] = [deque(maxlen=cfg.n_obs) for _ in range(num_envs)]
        self.generator = torch.Generator().manual_seed(seed) if seed is not None else None
        self.queries = np.zeros(num_envs, dtype=np.int64)  # policy queries since each env's reset
        self.query_seconds = 0.0  # wall time spent inside the policy, all envs
        self.query_calls = 0  # batched policy calls
        self.total_queries = 0  # per-env queries, all envs and episodes

    def _features(self, obs: Any) -> dict[str, np.ndarray]:
        """The batch keyed by feature name, each checked against the policy's shapes (one-line errors)."""
        cfg = self.policy.config
        if isinstance(obs, dict):
            try:
                named = {feature_name(k): np.asarray(v) for k, v in obs.items()}
            except ValueError as e:
                raise IlkitError(f"controller: {e}") from None
        else:
            named = {OBS: np.asarray(obs)}
        images = getattr(cfg, "images", None) or {}
        want = {OBS: tuple(cfg.obs_shape), **{k: tuple(v) for k, v in images.items()}}
        if set(named) != set(want):
            raise IlkitError(f"controller: the policy reads {', '.join(want)}, the observations hold {', '.join(named)}")
        for k, shape in want.items():
            a = named[k]
            if a.ndim < 1 or a.shape[1:] != shape or len(a) > self.num_envs:
                what = "observations" if k == OBS and not images else k
                raise IlkitError(f"controller expected {what} of shape (<= {self.num_envs}, {', '.join(map(str, shape))}) "
                                 f"(num_envs, *obs_shape), got {a.shape}")
        return named

    def reset(self, envs: list[int] | None = None) -> None:
        """Clears executor state and history for the given envs (default: all)."""
        for i in range(self.num_envs) if envs is None else envs:
            self.executors[i].reset()
            self.histories[i].clear()
            self.queries[i] = 0

    def _query(self, ask: list[int], keys: list[str]) -> None:
        """One batched policy call for the envs ``ask``, from their histories; each chunk goes to its executor."""
        stacked = {k: np.stack([np.stack([o[k] for o in self.histories[i]]) for i in ask]) for k in keys}  # (b, n_obs, ...)
        batch: Any = torch.from_numpy(stacked[OBS]).float()
        if len(stacked) > 1:
            batch = {OBS: batch, **{k: torch.from_numpy(v) for k, v in stacked.items() if k != OBS}}  # images stay uint8
        start = time.perf_counter()
        frozen = [self.executors[i].frozen() for i in ask]
        if any(f is not None and len(f) for f in frozen):
            chunks = inpaint_chunk(self.policy, batch, frozen, self.generator)  # (b, k, Da), frozen steps kept
        else:
            chunks = self.policy.predict_action_chunk(batch, generator=self.generator).cpu().numpy()  # (b, k, Da)
        self.query_seconds += time.perf_counter() - start
        self.query_calls += 1
        for i, chunk in zip(ask, chunks):
            self.executors[i].push(chunk)
            self.queries[i] += 1
            self.total_queries += 1

    def act(self, obs: Any, active: np.ndarray | None = None) -> np.ndarray:
        """obs (B, *obs_shape) for all envs (or an env's dict observation batched per key: ``state`` (B, d),
        ``image[.<cam>]`` (B, H, W, C)) -> actions (B, Da); rows not ``active`` are ignored (zeros)."""
        cfg = self.policy.config
        obs = self._features(obs)
        B = len(obs[OBS])
        active = np.ones(B, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        for i in np.flatnonzero(active):
            hist = self.histories[i]
            o = {k: np.array(v[i], copy=True) for k, v in obs.items()}  # a copy: envs may reuse their observation buffer
            if not hist:
                hist.extend([o] * hist.maxlen)  # first step: pad by repeating it, as training windows do
            else:
                hist.append(o)
        ask = [i for i in np.flatnonzero(active) if self.executors[i].needs_query()]
        if ask:
            self._query(ask, list(obs))
            # Under a delay D = M an episode's first chunk (waited for) is also when the next query goes out.
            again = [i for i in ask if self.executors[i].needs_query()] if self.delay else []
            if again:
                self._query(again, list(obs))
        out = np.zeros((B, cfg.action_dim), dtype=np.int64 if cfg.discrete else np.float32)
        for i in np.flatnonzero(active):
            out[i] = self.executors[i].pop()
        return out

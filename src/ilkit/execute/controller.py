"""Controller: a policy driving B envs, with one observation history and one executor per env."""

from __future__ import annotations

import time
from collections import deque

import numpy as np
import torch

from ilkit.errors import IlkitError
from ilkit.execute.executors import Executor, make_executor


class Controller:
    """Turns a chunk policy into per-step actions for ``num_envs`` envs, batching the policy queries.

    The observation history keeps the last ``n_obs`` observations; right after a reset it is filled by
    repeating the first observation (as the training windows pad the start of an episode). Chunks from
    ``policy.predict_action_chunk`` go only to the executors: this is the one road from chunks to actions.
    """

    def __init__(self, policy, num_envs: int = 1, execute: str | None = None, seed: int | None = None) -> None:
        self.policy = policy
        cfg = policy.config
        self.execute = execute or cfg.execute
        self.num_envs = num_envs
        self.executors: list[Executor] = [make_executor(self.execute, cfg.chunk, cfg.discrete) for _ in range(num_envs)]
        self.histories: list[deque[np.ndarray]] = [deque(maxlen=cfg.n_obs) for _ in range(num_envs)]
        self.generator = torch.Generator().manual_seed(seed) if seed is not None else None
        self.queries = np.zeros(num_envs, dtype=np.int64)  # policy queries since each env's reset
        self.query_seconds = 0.0  # wall time spent inside the policy, all envs
        self.query_calls = 0  # batched policy calls
        self.total_queries = 0  # per-env queries, all envs and episodes

    def reset(self, envs: list[int] | None = None) -> None:
        """Clears executor state and history for the given envs (default: all)."""
        for i in range(self.num_envs) if envs is None else envs:
            self.executors[i].reset()
            self.histories[i].clear()
            self.queries[i] = 0

    def act(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """obs (B, *obs_shape) for all envs -> actions (B, Da); rows not ``active`` are ignored (zeros)."""
        cfg = self.policy.config
        obs = np.asarray(obs)
        if obs.ndim < 1 or obs.shape[1:] != tuple(cfg.obs_shape) or len(obs) > self.num_envs:
            raise IlkitError(f"controller expected observations of shape (<= {self.num_envs}, "
                             f"{', '.join(map(str, cfg.obs_shape))}) (num_envs, *obs_shape), got {obs.shape}")
        B = len(obs)
        active = np.ones(B, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        for i in np.flatnonzero(active):
            hist = self.histories[i]
            o = np.array(obs[i], copy=True)  # a copy: envs may reuse their observation buffer
            if not hist:
                hist.extend([o] * hist.maxlen)  # first step: pad by repeating it, as training windows do
            else:
                hist.append(o)
        ask = [i for i in np.flatnonzero(active) if self.executors[i].needs_query()]
        if ask:
            batch = torch.from_numpy(np.stack([np.stack(self.histories[i]) for i in ask])).float()  # (b, n_obs, *obs)
            start = time.perf_counter()
            chunks = self.policy.predict_action_chunk(batch, generator=self.generator).cpu().numpy()  # (b, k, Da)
            self.query_seconds += time.perf_counter() - start
            self.query_calls += 1
            for i, chunk in zip(ask, chunks):
                self.executors[i].push(chunk)
                self.queries[i] += 1
                self.total_queries += 1
        out = np.zeros((B, cfg.action_dim), dtype=np.int64 if cfg.discrete else np.float32)
        for i in np.flatnonzero(active):
            out[i] = self.executors[i].pop()
        return out

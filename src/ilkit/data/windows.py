"""Training windows: for every step, an observation history and an action chunk.

For step t of an episode [s, e] with history ``n_obs`` and chunk ``k``::

    observations  o[t-n_obs+1] ... o[t]        indices clamped to s (the first obs repeats)
    actions       a[t] a[t+1] ... a[t+k-1]     indices clamped to e (the last action repeats)
    action_is_pad False ...      True when t+j > e

The index arrays are built once; a batch is one vectorized gather, with no per-sample Python loop.
"""

from __future__ import annotations

import logging

import numpy as np
import torch

from ilkit.data.dataset import StepArrays
from ilkit.data.schema import ACTION, ACTION_IS_PAD, OBS
from ilkit.errors import IlkitError

log = logging.getLogger("ilkit")


class Windows:
    """Indexable set of (obs history, action chunk, pad mask) windows over concatenated episodes."""

    def __init__(self, steps: StepArrays, n_obs: int = 1, chunk: int = 1) -> None:
        if n_obs < 1 or chunk < 1:
            raise IlkitError(f"n_obs and chunk must be >= 1, got n_obs={n_obs}, chunk={chunk}")
        self.n_obs, self.chunk = n_obs, chunk
        self.steps = steps
        n = len(steps.action)
        longest = max((m.length for m in steps.metas), default=0)
        if n and chunk > longest:
            log.warning("chunk %d is longer than every episode (the longest has %d steps): every chunk ends in padding "
                        "(action_is_pad), which the loss ignores", chunk, longest)
        t = np.arange(n, dtype=np.int64)
        start = steps.starts[steps.episode]  # (N,)
        end = steps.ends[steps.episode]  # (N,)
        obs_raw = t[:, None] + np.arange(-(n_obs - 1), 1)[None, :]  # (N, n_obs)
        act_raw = t[:, None] + np.arange(chunk)[None, :]  # (N, k)
        self.obs_index = torch.from_numpy(np.maximum(obs_raw, start[:, None]))
        self.action_index = torch.from_numpy(np.minimum(act_raw, end[:, None]))
        self.action_is_pad = torch.from_numpy(act_raw > end[:, None])
        self.episode = torch.from_numpy(steps.episode)
        self.obs = torch.from_numpy(np.ascontiguousarray(steps.obs)).float()
        act = torch.from_numpy(np.ascontiguousarray(steps.action))
        self.action = act.long() if act.dtype in (torch.int64, torch.int32) else act.float()
        self.images = {name: torch.from_numpy(np.ascontiguousarray(arr)) for name, arr in steps.images.items()}  # uint8, as stored

    def __len__(self) -> int:
        return len(self.obs_index)

    def batch(self, idx: torch.Tensor) -> dict[str, torch.Tensor]:
        """Gathers windows ``idx`` (B,): obs (B, n_obs, *obs_shape), action (B, k, *act_shape), pad (B, k),
        and per camera its images (B, n_obs, H, W, C) uint8 (the policy's encoder scales them)."""
        obs_index = self.obs_index[idx]
        return {
            OBS: self.obs[obs_index],
            ACTION: self.action[self.action_index[idx]],
            ACTION_IS_PAD: self.action_is_pad[idx],
            **{name: images[obs_index] for name, images in self.images.items()},
        }

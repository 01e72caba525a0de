"""Training windows: for every step, an observation history and an action chunk.

For step t of an episode [s, e] with history ``n_obs`` and chunk ``k``::

    observations  o[t-n_obs+1] ... o[t]        indices clamped to s (the first obs repeats)
    actions       a[t] a[t+1] ... a[t+k-1]     indices clamped to e (the last action repeats)
    action_is_pad False ...      True when t+j > e

The index arrays are built once; a batch is one vectorized gather, with no per-sample Python loop. Where
the state windows fit ``MATERIALIZE_BYTES`` (every step's observation history and action chunk, laid out
once), a batch is one ``index_select`` of whole rows per key; beyond it, rows are gathered per batch.
"""

from __future__ import annotations

import logging

import numpy as np
import torch

from ilkit.data.dataset import StepArrays
from ilkit.data.schema import ACTION, ACTION_IS_PAD, OBS
from ilkit.errors import IlkitError

log = logging.getLogger("ilkit")

MATERIALIZE_BYTES = 256 * 2**20
"""The most memory the laid-out state windows (observation histories plus action chunks) may take."""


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
        laid_out = (self.obs[:1].numel() * n_obs * self.obs.element_size() + self.action[:1].numel() * chunk * self.action.element_size()) * n
        self._laid_out = laid_out <= MATERIALIZE_BYTES
        if self._laid_out:  # the windows themselves, contiguous: a batch is then one row copy per key
            self._obs_windows = self.obs.unsqueeze(1) if n_obs == 1 else _gather(self.obs, self.obs_index)
            self._action_windows = _gather(self.action, self.action_index)

    def __len__(self) -> int:
        return len(self.obs_index)

    def batch(self, idx: torch.Tensor) -> dict[str, torch.Tensor]:
        """Gathers windows ``idx`` (B,): obs (B, n_obs, *obs_shape), action (B, k, *act_shape), pad (B, k),
        and per camera its images (B, n_obs, H, W, C) uint8 (the policy's encoder scales them)."""
        obs_index = self.obs_index.index_select(0, idx) if self.images or not self._laid_out else None
        if self._laid_out:
            obs, action = self._obs_windows.index_select(0, idx), self._action_windows.index_select(0, idx)
        else:
            obs, action = _gather(self.obs, obs_index), _gather(self.action, self.action_index.index_select(0, idx))
        return {
            OBS: obs,
            ACTION: action,
            ACTION_IS_PAD: self.action_is_pad.index_select(0, idx),
            **{name: _gather(images, obs_index) for name, images in self.images.items()},
        }


def _gather(rows: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``rows[index]`` for a (B, m) long ``index``: (B, m, *rows.shape[1:]), through one ``index_select``
    (several times faster than advanced indexing for the small batches of training)."""
    return rows.index_select(0, index.reshape(-1)).view(*index.shape, *rows.shape[1:])

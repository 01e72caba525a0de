"""Refit a trained policy's observation normalizer without changing what the policy computes.

Fine-tuning on new data (a DAgger round) would otherwise keep the statistics of the first data: the
learner's own states can lie many of those standard deviations out. The backbone's first layer is
linear in the normalized observation, ``h = W z + b`` with ``z = (o - shift) / scale``, so new
statistics are folded into it exactly:

    W'_j = W_j * scale'_j / scale_j        b' = b + sum_j W_j (shift'_j - shift_j) / scale_j

A dimension constant in the old statistics was never read (z = 0): it stays unread (W'_j = 0) until
training teaches otherwise. One constant in the new statistics reads 0 from now on, so its old value
(shift' - shift) / scale moves into the bias. Action statistics are left as they are.
"""

from __future__ import annotations

import numpy as np
import torch

from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import OBS
from ilkit.policies.policy import Policy


def _per_input(policy: Policy, normalizer: Normalizer) -> tuple[np.ndarray, np.ndarray]:
    """(shift, scale) of every number the backbone's first layer reads, in its order."""
    _, shift, scale = normalizer.stats[OBS]
    cfg = policy.config
    if cfg.obs_dims is not None:
        shift, scale = shift[cfg.obs_dims], scale[cfg.obs_dims]
    tile = (cfg.n_obs,) + (1,) * shift.ndim
    return np.tile(shift, tile).reshape(-1).astype(np.float64), np.tile(scale, tile).reshape(-1).astype(np.float64)


@torch.no_grad()
def refit_observation_normalizer(policy: Policy, new: Normalizer) -> None:
    """Gives ``policy`` the observation statistics of ``new`` and rescales its first layer to match."""
    old_shift, old_scale = _per_input(policy, policy.normalizer)
    new_shift, new_scale = _per_input(policy, new)
    layer = policy.backbone.inp
    w = layer.weight.double()
    read = old_scale > 0  # dims the old statistics let through
    safe_scale = np.where(read, old_scale, 1.0)
    ratio = np.where(read & (new_scale > 0), new_scale / safe_scale, 0.0)
    offset = np.where(read, (new_shift - old_shift) / safe_scale, 0.0)
    layer.bias.copy_((layer.bias.double() + w @ torch.as_tensor(offset)).to(layer.bias.dtype))
    layer.weight.copy_((w * torch.as_tensor(ratio)).to(layer.weight.dtype))
    stats = dict(policy.normalizer.stats)
    stats[OBS] = new.stats[OBS]
    policy.normalizer = Normalizer(stats)

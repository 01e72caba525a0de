"""The head contract: an output distribution over action chunks, given backbone features.

Every head maps features (B, F) to a distribution over normalized chunks (B, k, Da). Heads differ only
in that distribution; the backbone, normalizer, trainer and runner are shared.
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import nn


class Head(nn.Module):
    """Base class. Subclasses implement ``loss``, ``sample`` and (optionally) ``predict``."""

    name: ClassVar[str] = ""
    discrete: ClassVar[bool] = False
    """True for heads that need discrete actions (``categorical``); False for continuous ones."""

    def __init__(self, feature_dim: int, action_dim: int, chunk: int, choices: int | None = None) -> None:
        super().__init__()
        self.feature_dim, self.action_dim, self.chunk, self.choices = feature_dim, action_dim, chunk, choices

    def loss(self, features: torch.Tensor, actions: torch.Tensor, is_pad: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        """Training loss. features (B, F); actions (B, k, Da) normalized; is_pad (B, k) excluded from the loss."""
        raise NotImplementedError

    def sample(self, features: torch.Tensor, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """n samples per row: (B, n, k, Da) normalized (long for discrete heads)."""
        raise NotImplementedError

    def predict(self, features: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The chunk to execute: (B, k, Da). Default: one sample."""
        return self.sample(features, 1, generator)[:, 0]


def masked_mean(per_step: torch.Tensor, is_pad: torch.Tensor) -> torch.Tensor:
    """Mean of per-step losses (B, k) over the steps that are not padding."""
    keep = (~is_pad).to(per_step.dtype)
    return (per_step * keep).sum() / keep.sum().clamp_min(1.0)

"""``mse``: deterministic regression of the chunk. Averages the modes of a multimodal expert."""

from __future__ import annotations

import torch
from torch import nn

from ilkit.policies.heads.base import Head, masked_mean


class MSEHead(Head):
    """Linear map from features to the chunk, trained with mean squared error. No options."""

    name = "mse"

    def __init__(self, feature_dim: int, action_dim: int, chunk: int, choices: int | None = None) -> None:
        super().__init__(feature_dim, action_dim, chunk, choices)
        self.out = nn.Linear(feature_dim, chunk * action_dim)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.out(features).view(-1, self.chunk, self.action_dim)  # (B, k, Da)

    def loss(self, features, actions, is_pad):
        err = (self(features) - actions).pow(2).mean(-1)  # (B, k)
        loss = masked_mean(err, is_pad)
        return loss, {"mse": loss.item()}

    def sample(self, features, n, generator=None):
        return self(features).unsqueeze(1).expand(-1, n, -1, -1)  # (B, n, k, Da): a point mass

    def predict(self, features, generator=None):
        return self(features)

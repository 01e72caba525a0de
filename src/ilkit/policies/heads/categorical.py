"""``categorical``: independent logits per chunk step and action dim for discrete actions, cross-entropy."""

from __future__ import annotations

import torch
from torch import nn

from ilkit.policies.heads.base import Head, check_option, masked_mean


class CategoricalHead(Head):
    """Options: ``temperature`` (default 1.0) for sampling. Actions arrive as long (B, k, Da)."""

    name = "categorical"
    has_temperature = True
    discrete = True

    def __init__(self, feature_dim: int, action_dim: int, chunk: int, choices: int | None = None, temperature: float = 1.0) -> None:
        super().__init__(feature_dim, action_dim, chunk, choices)
        check_option(self.name, "choices", choices, isinstance(choices, int) and choices >= 2, "needs a discrete action space")
        check_option(self.name, "temperature", temperature, float(temperature) > 0, "use a number > 0")
        self.temperature = float(temperature)
        self.out = nn.Linear(feature_dim, chunk * action_dim * choices)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return self.out(features).view(-1, self.chunk, self.action_dim, self.choices)  # (B, k, Da, C)

    def loss(self, features, actions, is_pad):
        logits = self(features)
        ce = nn.functional.cross_entropy(logits.flatten(0, 2), actions.long().flatten(), reduction="none")
        loss = masked_mean(ce.view(actions.shape).mean(-1), is_pad)
        acc = masked_mean((logits.argmax(-1) == actions).float().mean(-1), is_pad)
        return loss, {"ce": loss.item(), "accuracy": acc.item()}

    def sample(self, features, n, generator=None):
        logits = self(features)  # (B, k, Da, C)
        B = logits.shape[0]
        probs = (logits / self.temperature).softmax(-1).flatten(0, 2)  # (B*k*Da, C)
        draws = torch.multinomial(probs, n, replacement=True, generator=generator)  # (B*k*Da, n)
        return draws.view(B, self.chunk, self.action_dim, n).permute(0, 3, 1, 2)  # (B, n, k, Da)

    def predict(self, features, generator=None):
        if self.deterministic:
            return self(features).argmax(-1)
        return super().predict(features, generator)

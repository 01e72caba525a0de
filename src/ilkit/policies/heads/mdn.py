"""``mdn``: a mixture density network over whole chunks.

Each of K components is a diagonal Gaussian over the full chunk (k steps x Da dims), so one component
is one coherent trajectory: a draw commits to a mode for the whole chunk instead of mixing modes step
by step. Trained by the mixture's negative log-likelihood (log-sum-exp over components).

A draw picks a component by its weight and returns that component's mean chunk. The modes live in the
components; a component's scales are what its mean does not explain (the expert's noise, and the step or
two by which the same swerve starts earlier or later), and drawing them adds independent noise to each
step, white across the chunk: it jitters a chunk that should be smooth and smears a decision the
weights have already taken (where a step's scale is a sizeable part of the distance between the modes,
as on the Fork's swerve step, two peaks become one band). ``sample_noise=True`` draws the full density.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ilkit.policies.heads.base import Head, check_option


def mixture_log_prob(logits: torch.Tensor, mean: torch.Tensor, scale: torch.Tensor, actions: torch.Tensor,
                     keep: torch.Tensor | None = None) -> torch.Tensor:
    """log p(chunk) of a diagonal Gaussian mixture.

    logits (B, K); mean, scale (B, K, k, Da); actions (B, k, Da); keep (B, k) masks padded steps out of
    every component's density (a padded step contributes log 1 = 0). Returns (B,).
    """
    z = (actions.unsqueeze(1) - mean) / scale
    lp = (-0.5 * z.pow(2) - scale.log() - 0.5 * math.log(2 * math.pi)).sum(-1)  # (B, K, k)
    if keep is not None:
        lp = lp * keep.unsqueeze(1).to(lp.dtype)
    return torch.logsumexp(torch.log_softmax(logits, -1) + lp.sum(-1), dim=-1)  # (B,)


class MDNHead(Head):
    """Options: ``components`` (K, default 5), ``min_scale`` (default 0.01, normalized units),
    ``sample_noise`` (default False: a draw is the drawn component's mean; True adds its Gaussian noise)."""

    name = "mdn"

    def __init__(self, feature_dim: int, action_dim: int, chunk: int, choices: int | None = None,
                 components: int = 5, min_scale: float = 0.01, sample_noise: bool = False) -> None:
        super().__init__(feature_dim, action_dim, chunk, choices)
        check_option(self.name, "components", components, isinstance(components, int) and components >= 1, "use an integer >= 1")
        check_option(self.name, "min_scale", min_scale, float(min_scale) > 0, "use a number > 0")
        self.components, self.min_scale, self.sample_noise = components, float(min_scale), bool(sample_noise)
        self.size = chunk * action_dim
        self.out = nn.Linear(feature_dim, components * (1 + 2 * self.size))

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """features (B, F) -> logits (B, K), mean (B, K, k, Da), scale (B, K, k, Da)."""
        B, K = features.shape[0], self.components
        raw = self.out(features)
        logits = raw[:, :K]
        mean, scale = raw[:, K:].view(B, K, self.chunk, self.action_dim, 2).unbind(-1)
        return logits, mean, nn.functional.softplus(scale) + self.min_scale

    def log_prob(self, features: torch.Tensor, actions: torch.Tensor, is_pad: torch.Tensor | None = None) -> torch.Tensor:
        """log p(chunk | features) over the non-padded steps: (B,)."""
        return mixture_log_prob(*self(features), actions, None if is_pad is None else ~is_pad)

    def loss(self, features, actions, is_pad):
        logits, mean, scale = self(features)
        lp = mixture_log_prob(logits, mean, scale, actions, ~is_pad)
        nll = -lp.sum() / (~is_pad).sum().clamp_min(1)  # per valid step, comparable to the other heads
        entropy = -(logits.softmax(-1) * logits.log_softmax(-1)).sum(-1).mean()
        return nll, {"nll": nll.item(), "weight_entropy": entropy.item()}

    def sample(self, features, n, generator=None):
        logits, mean, scale = self(features)
        B = features.shape[0]
        comp = torch.multinomial(logits.softmax(-1), n, replacement=True, generator=generator)  # (B, n)
        idx = comp[:, :, None, None].expand(B, n, self.chunk, self.action_dim)
        mu, sd = mean.gather(1, idx), scale.gather(1, idx)  # (B, n, k, Da)
        if not self.sample_noise:
            return mu
        return mu + sd * torch.randn(mu.shape, generator=generator, device=mu.device, dtype=mu.dtype)

    def predict(self, features, generator=None):
        if not self.deterministic:
            return super().predict(features, generator)
        logits, mean, _ = self(features)
        best = logits.argmax(-1)  # the most likely component's mean
        return mean[torch.arange(len(best)), best]

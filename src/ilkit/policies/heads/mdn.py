"""``mdn``: a mixture density network over whole chunks.

Each of K components is a Gaussian over the full chunk (k steps x Da dims) with its own mean chunk and
one scale per action dim, shared by the chunk's steps, so one component is one coherent trajectory plus
white noise: a draw commits to a mode for the whole chunk instead of mixing modes step by step. Trained
by the mixture's negative log-likelihood (log-sum-exp over components).

Why one scale per component, not one per step: with a scale per step, a step the mean does not fit yet
(the Fork's swerve step, where the steering jumps from 0 to full in one step) can widen its own scale
instead, and its error then weighs 1/scale^2 less in the loss than the other steps'. The one step that
carries the decision stops teaching the network, and each side's component ends up averaging "swerve
now" and "swerve next step" (a first step part-way between 0 and full steering). With a shared
scale every step's error costs the same, as in MSE within a component, so a different timing has to
become a component of its own.

A draw picks a component by its weight and returns that component's mean chunk. The modes live in the
components; the scale is what a mean does not explain (the expert's noise), and drawing it adds noise
to each step independently: it jitters a chunk that should be smooth and smears a decision the weights
have already taken. ``sample_noise=True`` draws the full density.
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
        self.out = nn.Linear(feature_dim, components * (1 + self.size + action_dim))

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """features (B, F) -> logits (B, K), mean (B, K, k, Da), scale (B, K, k, Da) (equal over k)."""
        B, K, k, Da = features.shape[0], self.components, self.chunk, self.action_dim
        raw = self.out(features)
        logits = raw[:, :K]
        mean = raw[:, K:K + K * self.size].view(B, K, k, Da)
        scale = nn.functional.softplus(raw[:, K + K * self.size:]).view(B, K, 1, Da) + self.min_scale
        return logits, mean, scale.expand(B, K, k, Da)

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

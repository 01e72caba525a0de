"""``gaussian``: a diagonal Gaussian per chunk step, trained by negative log-likelihood.

One mean per action, so it still cannot represent two separate modes: on a bimodal expert its mean
sits between them and its spread covers both (the collapse that the tests assert).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ilkit.policies.heads.base import Head, check_option, masked_mean

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0
_EDGE = 1e-4  # atanh(+-1) is infinite: squashed targets are kept this far inside (-1, 1)


def gaussian_log_prob(mean: torch.Tensor, log_std: torch.Tensor, actions: torch.Tensor, squash: bool) -> torch.Tensor:
    """log p(actions) per chunk step, summed over action dims: inputs (B, k, Da) -> (B, k).

    With ``squash`` the action is a = tanh(u), u ~ N(mean, std), so
    log p(a) = log N(u) - sum log(1 - tanh(u)^2), with log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)).
    """
    if squash:
        u = torch.atanh(actions.clamp(-1 + _EDGE, 1 - _EDGE))
    else:
        u = actions
    z = (u - mean) * torch.exp(-log_std)
    lp = -0.5 * z.pow(2) - log_std - 0.5 * math.log(2 * math.pi)
    if squash:
        lp = lp - 2 * (math.log(2) - u - nn.functional.softplus(-2 * u))
    return lp.sum(-1)


class GaussianHead(Head):
    """Options: ``squash`` (bool, default False): tanh-squash samples into (-1, 1) with the log-det correction."""

    name = "gaussian"

    def __init__(self, feature_dim: int, action_dim: int, chunk: int, choices: int | None = None, squash: bool = False) -> None:
        super().__init__(feature_dim, action_dim, chunk, choices)
        check_option(self.name, "squash", squash, isinstance(squash, bool), "use true or false")
        self.squash = squash
        self.out = nn.Linear(feature_dim, 2 * chunk * action_dim)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """features (B, F) -> mean, log_std (B, k, Da) of the (pre-squash) Gaussian."""
        mean, log_std = self.out(features).view(-1, self.chunk, self.action_dim, 2).unbind(-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def log_prob(self, features: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """log p(chunk step | features): (B, k)."""
        mean, log_std = self(features)
        return gaussian_log_prob(mean, log_std, actions, self.squash)

    def loss(self, features, actions, is_pad):
        mean, log_std = self(features)
        nll = masked_mean(-gaussian_log_prob(mean, log_std, actions, self.squash), is_pad)
        return nll, {"nll": nll.item(), "std": log_std.exp().mean().item()}

    def sample(self, features, n, generator=None):
        mean, log_std = self(features)
        mean, std = mean.unsqueeze(1), log_std.exp().unsqueeze(1)  # (B, 1, k, Da)
        shape = (mean.shape[0], n, self.chunk, self.action_dim)
        u = mean + std * torch.randn(shape, generator=generator, device=mean.device, dtype=mean.dtype)
        return torch.tanh(u) if self.squash else u  # (B, n, k, Da)

    def predict(self, features, generator=None):
        if not self.deterministic:
            return super().predict(features, generator)
        mean, _ = self(features)
        return torch.tanh(mean) if self.squash else mean

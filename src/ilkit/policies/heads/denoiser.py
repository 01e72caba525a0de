"""The conditional network shared by ``diffusion`` and ``flow``: (noisy chunk, time, features) -> chunk.

Conditioning is strong on purpose: the observation features and a sinusoidal time embedding enter at
the input and again in every residual block through FiLM (per-block scale and shift), so the
observation shapes every layer rather than being concatenated once.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from ilkit.policies.backbones import ResidualBlock


def sinusoidal(t: torch.Tensor, dim: int, scale: float = 1000.0) -> torch.Tensor:
    """t (B,) in [0, 1] -> (B, dim) sin/cos features at geometric frequencies (as in DDPM)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10_000.0) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    angles = scale * t.float().unsqueeze(-1) * freqs
    return torch.cat([angles.sin(), angles.cos()], -1)


class Denoiser(nn.Module):
    """MLP with FiLM residual blocks over the flattened chunk (B, k*Da)."""

    def __init__(self, size: int, feature_dim: int, hidden: int = 256, depth: int = 3, time_dim: int = 64) -> None:
        super().__init__()
        self.time_dim = time_dim
        self.time = nn.Sequential(nn.Linear(time_dim, time_dim), nn.GELU(), nn.Linear(time_dim, time_dim))
        cond_dim = feature_dim + time_dim
        self.inp = nn.Linear(size + cond_dim, hidden)
        self.blocks = nn.ModuleList(ResidualBlock(hidden, cond_dim=cond_dim) for _ in range(depth))
        self.norm = nn.LayerNorm(hidden)
        self.out = nn.Linear(hidden, size)

    def forward(self, x: torch.Tensor, t: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """x (B, k*Da), t (B,) in [0, 1], features (B, F) -> (B, k*Da)."""
        cond = torch.cat([features, self.time(sinusoidal(t, self.time_dim))], -1)  # (B, F + time_dim)
        h = self.inp(torch.cat([x, cond], -1))
        for block in self.blocks:
            h = block(h, cond)
        return self.out(self.norm(h))

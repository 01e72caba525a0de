"""Shared observation encoders. Heads receive a built backbone; they never build their own."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ilkit.policies import fastpath


class ResidualBlock(nn.Module):
    """Pre-norm residual MLP block: x + W2 act(W1 LN(x)), optionally FiLM-modulated by a condition."""

    def __init__(self, dim: int, cond_dim: int | None = None, dropout: float = 0.0) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.fc1 = nn.Linear(dim, 2 * dim)
        self.fc2 = nn.Linear(2 * dim, dim)
        self.drop = nn.Dropout(dropout)
        # FiLM: per-block scale and shift from the condition (observation features + time embedding).
        self.film = nn.Linear(cond_dim, 2 * dim) if cond_dim else None
        if self.film is not None:
            nn.init.zeros_(self.film.weight)
            nn.init.zeros_(self.film.bias)

    def forward(self, x: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        h = self.norm(x)
        if self.film is not None:
            assert cond is not None, "a FiLM block needs its condition"
            scale, shift = self.film(cond).chunk(2, dim=-1)
            h = h * (1 + scale) + shift
        return x + self.fc2(self.drop(nn.functional.gelu(self.fc1(h))))


class MLPBackbone(nn.Module):
    """Flattens the observation history (B, n_obs, *obs_shape) and encodes it to features (B, hidden)."""

    def __init__(self, in_dim: int, hidden: int = 256, depth: int = 3, dropout: float = 0.0) -> None:
        super().__init__()
        self.out_dim = hidden
        self.inp = nn.Linear(in_dim, hidden)
        self.blocks = nn.ModuleList(ResidualBlock(hidden, dropout=dropout) for _ in range(depth))
        self.norm = nn.LayerNorm(hidden)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if fastpath.enabled(self, obs):  # inference on the CPU: the same layers in numpy (ilkit.policies.fastpath)
            return torch.from_numpy(self._forward_numpy(fastpath.view(obs.flatten(1))))
        x = self.inp(obs.flatten(1))  # (B, hidden)
        for block in self.blocks:
            x = block(x)
        return self.norm(x)

    def _forward_numpy(self, obs: np.ndarray) -> np.ndarray:
        w, b = fastpath.linear(self.inp)
        x = obs @ w
        x += b
        for block in self.blocks:
            x = fastpath.residual_block(block, x)
        x = fastpath.layer_norm(x, self.norm.eps)
        x *= fastpath.view(self.norm.weight)
        x += fastpath.view(self.norm.bias)
        return x


class VisionBackbone(nn.Module):
    """Camera images and a low-dimensional state (each with an ``n_obs`` history) -> features (B, hidden).

    One image encoder per camera (``ilkit.policies.encoders.MultiCameraEncoder``: ``kind``, ``feature_dim``
    features a frame, random crops in training) joined with the normalized state and projected to
    ``hidden``, then ``depth`` residual MLP blocks as in ``MLPBackbone``. ``forward`` takes
    ``{"state": (B, n_obs, d), <camera>: (B, n_obs, H, W, C) uint8}``."""

    def __init__(self, cameras: dict[str, tuple[int, ...]], state_dim: int, n_obs: int, hidden: int = 256, depth: int = 3,
                 dropout: float = 0.0, kind: str = "conv", feature_dim: int = 64, crop: tuple[int, int] | None = None) -> None:
        super().__init__()
        from ilkit.policies.encoders import MultiCameraEncoder

        self.out_dim = hidden
        self.cameras = list(cameras)
        self.encoder = MultiCameraEncoder({k: tuple(v) for k, v in cameras.items()}, state_dim if state_dim > 0 else None, hidden,
                                          kind=kind, n_obs=n_obs, feature_dim=feature_dim, crop=tuple(crop) if crop else None)
        self.blocks = nn.ModuleList(ResidualBlock(hidden, dropout=dropout) for _ in range(depth))
        self.norm = nn.LayerNorm(hidden)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        x = self.encoder({k: obs[k] for k in self.cameras}, obs.get("state"))
        for block in self.blocks:
            x = block(x)
        return self.norm(x)

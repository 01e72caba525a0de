"""The conditional network shared by ``diffusion`` and ``flow``: (noisy chunk, time, features) -> chunk.

Conditioning is strong on purpose: the observation features and a sinusoidal time embedding enter at
the input and again in every residual block through FiLM (per-block scale and shift), so the
observation shapes every layer rather than being concatenated once.

Sampling calls the network once per step with the same features and a time from a fixed schedule, so
everything that depends only on (features, t) -- the time embedding, the conditioning part of the input
layer and every block's FiLM scale and shift -- is computed once per decision for all steps
(``condition``), and a step (``step``) runs only the layers that read the noisy chunk::

    condition(features (B, F), times (S,))  -> Conditioning   once per decision
    step(x (B, k*Da), cond, i)              -> (B, k*Da)       per step: == forward(x, times[i], features)

Where ``ilkit.policies.fastpath.enabled`` holds (inference on the CPU), ``condition`` returns a
``NumpyConditioning`` and ``step`` runs in numpy on it, with each block's LayerNorm affine folded into
its FiLM scale and shift once per decision: (LN(h) g + b)(1 + s) + c = LN(h) [g (1 + s)] + [b (1 + s) + c].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ilkit.policies import fastpath
from ilkit.policies.backbones import ResidualBlock


def sinusoidal(t: torch.Tensor, dim: int, scale: float = 1000.0) -> torch.Tensor:
    """t (B,) in [0, 1] -> (B, dim) sin/cos features at geometric frequencies (as in DDPM)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10_000.0) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    angles = scale * t.float().unsqueeze(-1) * freqs
    return torch.cat([angles.sin(), angles.cos()], -1)


@dataclass
class Conditioning:
    """The (features, t)-only terms of every sampling step: ``inp[i]`` (B, hidden) is the input layer's
    bias plus its conditioning part at step i; ``film[i][b]`` is block b's (1 + scale, shift), each (B, hidden)."""

    inp: list[torch.Tensor]
    film: list[list[tuple[torch.Tensor, torch.Tensor]]]


@dataclass
class NumpyConditioning:
    """``Conditioning`` for the numpy path: ``inp`` (S, B, hidden) as above; ``scale`` and ``shift``
    (S, depth, B, hidden), block b's LayerNorm affine and FiLM folded: LN(h) * scale + shift; and the
    views of the weights a step reads, taken once per decision."""

    inp: np.ndarray
    scale: np.ndarray
    shift: np.ndarray
    x_in: np.ndarray
    """(k*Da, hidden): the input layer's columns that read the noisy chunk, transposed."""
    blocks: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    """Per block: LayerNorm eps, fc1 (W^T, b), fc2 (W^T, b)."""
    head: tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    """The final LayerNorm (eps, weight, bias) and the output layer (W^T, b)."""


class Denoiser(nn.Module):
    """MLP with FiLM residual blocks over the flattened chunk (B, k*Da)."""

    def __init__(self, size: int, feature_dim: int, hidden: int = 256, depth: int = 3, time_dim: int = 64) -> None:
        super().__init__()
        self.size, self.feature_dim, self.time_dim = size, feature_dim, time_dim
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

    def condition(self, features: torch.Tensor, times: torch.Tensor) -> Conditioning | NumpyConditioning:
        """features (B, F), the sampler's times (S,) in [0, 1] -> the terms ``step`` reuses at each of them.

        A linear layer over [features, time embedding] splits into a features part (B rows, once) and a
        time part (S rows, once), added by broadcasting, instead of (S * B) rows of the full layer."""
        Fd, D = self.feature_dim, self.size
        temb = self.time(sinusoidal(times, self.time_dim))  # (S, time_dim)
        if fastpath.enabled(self, features):
            return self._condition_numpy(fastpath.view(features), fastpath.view(temb))

        def split(weight: torch.Tensor, bias: torch.Tensor, start: int) -> torch.Tensor:
            # (S, B, out): W_f features + W_t temb + b, where the input layer's x columns come first.
            wf, wt = weight[:, start:start + Fd], weight[:, start + Fd:]
            return (F.linear(features, wf) + F.linear(temb, wt, bias).unsqueeze(1))

        inp = split(self.inp.weight, self.inp.bias, D).unbind(0)
        films = []
        for block in self.blocks:
            scale, shift = split(block.film.weight, block.film.bias, 0).chunk(2, dim=-1)  # (S, B, hidden) each
            films.append(list(zip((scale + 1).unbind(0), shift.unbind(0))))
        return Conditioning(list(inp), [list(step) for step in zip(*films)] if films else [[] for _ in inp])

    def _condition_numpy(self, features: np.ndarray, temb: np.ndarray) -> NumpyConditioning:
        Fd, D = self.feature_dim, self.size

        def split(layer: nn.Linear, start: int) -> np.ndarray:  # (S, B, out), as in ``condition``
            w, b = fastpath.linear(layer)  # (in, out), (out,)
            return (features @ w[start:start + Fd])[None] + (temb @ w[start + Fd:] + b)[:, None]

        scales, shifts = [], []
        for block in self.blocks:
            scale, shift = np.split(split(block.film, 0), 2, axis=-1)  # (S, B, hidden) each
            scale += 1.0
            scales.append(scale * fastpath.view(block.norm.weight))
            shifts.append(scale * fastpath.view(block.norm.bias) + shift)
        inp = split(self.inp, D)
        S, B, H = inp.shape
        if self.blocks:
            scale, shift = np.stack(scales, 1), np.stack(shifts, 1)
        else:
            scale = shift = np.zeros((S, 0, B, H), np.float32)
        v = fastpath.view
        blocks = [(block.norm.eps, *fastpath.linear(block.fc1), *fastpath.linear(block.fc2)) for block in self.blocks]
        head = (self.norm.eps, v(self.norm.weight), v(self.norm.bias), *fastpath.linear(self.out))
        return NumpyConditioning(inp, scale, shift, v(self.inp.weight)[:, :D].T, blocks, head)

    def step(self, x: torch.Tensor, cond: Conditioning | NumpyConditioning, i: int) -> torch.Tensor:
        """x (B, k*Da) at the sampler's i-th time -> (B, k*Da); equals ``forward(x, times[i], features)``."""
        if isinstance(cond, NumpyConditioning):
            return torch.from_numpy(self._step_numpy(fastpath.view(x), cond, i))
        h = torch.addmm(cond.inp[i], x, self.inp.weight[:, : self.size].t())  # (B, hidden)
        for block, (scale1, shift) in zip(self.blocks, cond.film[i]):
            z = F.layer_norm(h, block.norm.normalized_shape, block.norm.weight, block.norm.bias, block.norm.eps)
            z = F.gelu(F.linear(torch.addcmul(shift, z, scale1), block.fc1.weight, block.fc1.bias))
            h = torch.addmm(h, z, block.fc2.weight.t()).add_(block.fc2.bias)
        h = F.layer_norm(h, self.norm.normalized_shape, self.norm.weight, self.norm.bias, self.norm.eps)
        return F.linear(h, self.out.weight, self.out.bias)

    @staticmethod
    def _step_numpy(x: np.ndarray, cond: NumpyConditioning, i: int) -> np.ndarray:
        h = x @ cond.x_in
        h += cond.inp[i]
        for (eps, w1, b1, w2, b2), scale, shift in zip(cond.blocks, cond.scale[i], cond.shift[i]):
            z = fastpath.layer_norm(h, eps)
            z *= scale
            z += shift
            u = z @ w1
            u += b1
            h += fastpath.gelu(u) @ w2
            h += b2
        eps, weight, bias, w, b = cond.head
        z = fastpath.layer_norm(h, eps)
        z *= weight
        z += bias
        out = z @ w
        out += b
        return out

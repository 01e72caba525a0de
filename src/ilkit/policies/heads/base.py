"""The head contract: an output distribution over action chunks, given backbone features.

Every head maps features (B, F) to a distribution over normalized chunks (B, k, Da). Heads differ only
in that distribution; the backbone, normalizer, trainer and runner are shared.

Eval-time options (``set_inference``) change how a trained head draws its chunk without retraining and
are not saved in the checkpoint: ``deterministic`` (use the distribution's mean/mode instead of a draw,
for heads that have one), ``steps`` (integration/denoising steps, for diffusion and flow) and
``temperature`` (softmax temperature of the draws, for categorical and ar).
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import nn

from ilkit.errors import IlkitError


class Head(nn.Module):
    """Base class. Subclasses implement ``loss``, ``sample`` and (optionally) ``predict``."""

    name: ClassVar[str] = ""
    discrete: ClassVar[bool] = False
    """True for heads that need discrete actions (``categorical``); False for continuous ones."""
    has_mode: ClassVar[bool] = True
    """Whether ``set_inference(deterministic=True)`` makes sense (a mean or mode to return)."""
    has_steps: ClassVar[bool] = False
    """Whether ``set_inference(steps=N)`` makes sense (an iterative sampler)."""
    has_temperature: ClassVar[bool] = False
    """Whether ``set_inference(temperature=T)`` makes sense (draws from a softmax)."""
    takes_noise: ClassVar[bool] = False
    """Whether ``loss`` takes ``noise=`` (B, k, Da): the sampler's noise paired with each chunk (flow, for reflow)."""

    def __init__(self, feature_dim: int, action_dim: int, chunk: int, choices: int | None = None) -> None:
        super().__init__()
        self.feature_dim, self.action_dim, self.chunk, self.choices = feature_dim, action_dim, chunk, choices
        self.deterministic = False
        self.inference_steps: int | None = None

    def loss(self, features: torch.Tensor, actions: torch.Tensor, is_pad: torch.Tensor) -> tuple[torch.Tensor, dict[str, float]]:
        """Training loss. features (B, F); actions (B, k, Da) normalized; is_pad (B, k) excluded from the loss."""
        raise NotImplementedError

    def sample(self, features: torch.Tensor, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """n samples per row: (B, n, k, Da) normalized (long for discrete heads)."""
        raise NotImplementedError

    def predict(self, features: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """The chunk to execute: (B, k, Da). Default: one sample."""
        return self.sample(features, 1, generator)[:, 0]

    def fit_data(self, actions: torch.Tensor) -> None:
        """Called once before training with every normalized dataset action (N, Da). Default: nothing."""

    def set_inference(self, *, deterministic: bool | None = None, steps: int | None = None,
                      temperature: float | None = None) -> None:
        """Eval-time options; None leaves an option as it is. Bad combinations are a one-line IlkitError."""
        if deterministic is not None:
            if deterministic and not self.has_mode:
                raise IlkitError(f"policy {self.name!r} has no mean or mode to use: --deterministic applies to "
                                 "mse, gaussian, mdn, categorical and ar (seed the evaluation instead)")
            self.deterministic = bool(deterministic)
        if steps is not None:
            if not self.has_steps:
                raise IlkitError(f"policy {self.name!r} has no sampling steps: --inference-steps applies to diffusion and flow")
            if steps < 1:
                raise IlkitError(f"--inference-steps must be >= 1, got {steps}")
            self.inference_steps = int(steps)
        if temperature is not None:
            if not self.has_temperature:
                raise IlkitError(f"policy {self.name!r} has no softmax temperature: --temperature applies to categorical and ar")
            if not temperature > 0:
                raise IlkitError(f"--temperature must be > 0, got {temperature}")
            self.temperature = float(temperature)


def masked_mean(per_step: torch.Tensor, is_pad: torch.Tensor) -> torch.Tensor:
    """Mean of per-step losses (B, k) over the steps that are not padding."""
    keep = (~is_pad).to(per_step.dtype)
    return (per_step * keep).sum() / keep.sum().clamp_min(1.0)


def fill_padding(actions: torch.Tensor, is_pad: torch.Tensor) -> torch.Tensor:
    """Replaces padded steps of (B, k, Da) by the last non-padded step before them.

    Heads that read the whole chunk as an input (diffusion, flow, ar) use this so that whatever sits in
    padded steps cannot leak into the loss of the real steps.
    """
    B, k = is_pad.shape
    t = torch.arange(k, device=actions.device).expand(B, k)
    last = torch.where(is_pad, torch.zeros_like(t), t).cummax(dim=1).values  # (B, k) index of the step to copy
    return actions.gather(1, last.unsqueeze(-1).expand_as(actions))


def check_option(head: str, name: str, value: object, ok: bool, what: str) -> None:
    """One-line error for a bad head option (``--head-kwargs``)."""
    if not ok:
        raise IlkitError(f"policy {head!r}: head option {name}={value!r} is invalid: {what}")

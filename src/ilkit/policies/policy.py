"""The policy contract shared by every head: normalizer + backbone + head.

    compute_loss(batch)        -> (loss, metrics)         raw batch in, normalized inside
    predict_action_chunk(obs)  -> (B, k, Da)              raw obs history in, raw actions out
    sample(obs, n)             -> (B, n, k, Da)           n draws from the head's distribution
    select_action(obs)         -> (Da,)                   one env step, always through an executor
    reset()                                               clears the executor and history
    set_inference(deterministic=, steps=, temperature=)   eval-time sampling options (not saved)

``forward`` stays the modules' own. Data flows one way: dataset -> normalizer -> backbone -> head.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from ilkit.data.normalizer import Normalizer
from ilkit.data.schema import ACTION, ACTION_IS_PAD, OBS
from ilkit.errors import IlkitError
from ilkit.policies.backbones import MLPBackbone
from ilkit.policies.config import PolicyConfig
from ilkit.policies.heads.base import Head


class ActsThroughController:
    """``select_action`` / ``reset`` for anything with ``config`` and ``predict_action_chunk`` (a Policy, an Ensemble)."""

    config: PolicyConfig
    _controller: Any

    def select_action(self, obs: np.ndarray) -> np.ndarray:
        """One observation (*obs_shape) in, one action (Da,) out, through the executor ``config.execute``.

        Chunks never reach the env except through an executor, so ensembling cannot be skipped by
        accident: a temporal-ensembling checkpoint ensembles here exactly as in ``ilkit eval``. Changing
        ``config.execute`` starts a fresh executor (and history) at the next call.
        """
        from ilkit.execute.controller import Controller

        if self._controller is None or self._controller.execute != self.config.execute:
            self._controller = Controller(self, num_envs=1, execute=self.config.execute)
        return self._controller.act(np.asarray(obs)[None])[0]

    def reset(self) -> None:
        """Clears the executor queue and observation history of ``select_action`` (call between episodes)."""
        if self._controller is not None:
            self._controller.reset()


class Policy(ActsThroughController, nn.Module):
    """A behaviour-cloning policy over action chunks."""

    def __init__(self, config: PolicyConfig, normalizer: Normalizer, backbone: nn.Module, head: Head) -> None:
        super().__init__()
        self.config, self.normalizer, self.backbone, self.head = config, normalizer, backbone, head
        self._controller: Any = None

    # ---- training -----------------------------------------------------------------------------------
    def compute_loss(self, batch: dict[str, torch.Tensor], obs_noise: float = 0.0) -> tuple[torch.Tensor, dict[str, float]]:
        """batch: obs (B, n_obs, *obs_shape), action (B, k, Da), action_is_pad (B, k); all raw.

        ``obs_noise`` > 0 adds Gaussian noise of that std to the *normalized* observations (a training
        augmentation, so one number means the same for every dimension whatever its units)."""
        z = self.read(batch[OBS])
        if obs_noise > 0:
            z = z + obs_noise * torch.randn_like(z)
        features = self.backbone(z)
        actions = batch[ACTION]
        if not self.config.discrete:
            actions = self.normalizer.normalize(ACTION, actions.float())
        return self.head.loss(features, actions, batch[ACTION_IS_PAD])

    def fit_data(self, actions: torch.Tensor) -> None:
        """Shows the head every raw dataset action (N, Da) once before training (e.g. quantile bins for ar)."""
        if not self.config.discrete:
            actions = self.normalizer.normalize(ACTION, actions.float())
        self.head.fit_data(actions)

    def read(self, obs: torch.Tensor) -> torch.Tensor:
        """Raw observation history (B, n_obs, *obs_shape) -> the normalized numbers the backbone reads."""
        z = self.normalizer.normalize(OBS, obs.float())
        if self.config.obs_dims is not None:
            z = z[..., self.config.obs_dims]
        return z

    def encode(self, obs: torch.Tensor) -> torch.Tensor:
        """Raw observation history (B, n_obs, *obs_shape) -> features (B, F)."""
        return self.backbone(self.read(obs))

    # ---- inference ----------------------------------------------------------------------------------
    @torch.no_grad()
    def predict_action_chunk(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Raw obs history (B, n_obs, *obs_shape) -> raw action chunk (B, k, Da)."""
        return self._decode(self.head.predict(self.encode(obs), generator))

    @torch.no_grad()
    def sample(self, obs: torch.Tensor, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """Raw obs history (B, n_obs, *obs_shape) -> n raw chunks per row (B, n, k, Da)."""
        return self._decode(self.head.sample(self.encode(obs), n, generator))

    def set_inference(self, *, deterministic: bool | None = None, steps: int | None = None,
                      temperature: float | None = None) -> None:
        """Eval-time sampling options, not saved in the checkpoint (``ilkit eval --deterministic``,
        ``--inference-steps N``, ``--temperature T``): the mean/mode instead of a draw, the diffusion/flow
        step count, and the softmax temperature of categorical/ar draws."""
        self.head.set_inference(deterministic=deterministic, steps=steps, temperature=temperature)

    def _decode(self, chunk: torch.Tensor) -> torch.Tensor:
        if self.config.discrete:
            return chunk.long()
        return self.normalizer.unnormalize(ACTION, chunk)

    def num_params(self) -> int:
        return sum(p.numel() for p in self.parameters())


def build_policy(config: PolicyConfig, normalizer: Normalizer) -> Policy:
    """Builds the backbone and the named head from a config; the registry is the only lookup."""
    from ilkit.policies.registry import HEADS

    if config.head not in HEADS:
        raise IlkitError(f"unknown policy {config.head!r}: use one of {', '.join(HEADS)}")
    head_cls = HEADS[config.head]
    if head_cls.discrete != config.discrete:
        need = "discrete" if head_cls.discrete else "continuous"
        have = "discrete" if config.discrete else "continuous"
        raise IlkitError(f"policy {config.head!r} needs {need} actions but the data has {have} actions")
    backbone = MLPBackbone(config.n_obs * config.obs_size, config.hidden, config.depth, config.dropout)
    try:
        head = head_cls(backbone.out_dim, config.action_dim, config.chunk, config.action_choices, **config.head_kwargs)
    except TypeError as e:
        raise IlkitError(f"policy {config.head!r}: bad head option ({e})") from None
    return Policy(config, normalizer, backbone, head)

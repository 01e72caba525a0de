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
from ilkit.data.schema import ACTION, ACTION_IS_PAD, ACTION_NOISE, OBS
from ilkit.errors import IlkitError

Obs = Any
"""An observation batch: a tensor (B, n_obs, *obs_shape), or a dict of ``observation.state`` and camera images."""
from ilkit.policies.backbones import MLPBackbone, VisionBackbone
from ilkit.policies.config import PolicyConfig
from ilkit.policies.heads.base import Head


class ActsThroughController:
    """``select_action`` / ``reset`` for anything with ``config`` and ``predict_action_chunk`` (a Policy, an Ensemble)."""

    config: PolicyConfig
    _controller: Any

    def select_action(self, obs: Any) -> np.ndarray:
        """One observation (*obs_shape, or an env's dict of state and images) in, one action (Da,) out,
        through the executor ``config.execute``.

        Chunks never reach the env except through an executor, so ensembling cannot be skipped by
        accident: a temporal-ensembling checkpoint ensembles here exactly as in ``ilkit eval``. Changing
        ``config.execute`` starts a fresh executor (and history) at the next call.
        """
        from ilkit.execute.controller import Controller

        if self._controller is None or self._controller.execute != self.config.execute:
            self._controller = Controller(self, num_envs=1, execute=self.config.execute)
        from ilkit.envs.spaces import stack_obs

        return self._controller.act(stack_obs([obs if isinstance(obs, dict) else np.asarray(obs)]))[0]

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
        """batch: obs (B, n_obs, *obs_shape), action (B, k, Da), action_is_pad (B, k), and per camera of
        ``config.images`` its images (B, n_obs, H, W, C) uint8; all raw. Optionally ``action.noise``
        (B, k, Da): the sampler noise paired with each chunk, for heads with ``takes_noise`` (flow; reflow
        distillation trains on such pairs); any other head is a one-line error.

        ``obs_noise`` > 0 adds Gaussian noise of that std to the *normalized* state (a training
        augmentation, so one number means the same for every dimension whatever its units)."""
        obs = {OBS: batch[OBS], **{k: batch[k] for k in self.config.images}} if self.config.images else batch[OBS]
        z = self.read(obs)
        if obs_noise > 0:
            if isinstance(z, dict):
                z = {**z, "state": z["state"] + obs_noise * torch.randn_like(z["state"])}
            else:
                z = z + obs_noise * torch.randn_like(z)
        features = self.backbone(z)
        actions = batch[ACTION]
        if not self.config.discrete:
            actions = self.normalizer.normalize(ACTION, actions.float())
        if ACTION_NOISE in batch:
            if not self.head.takes_noise:
                raise IlkitError(f"policy {self.config.head!r} trains on fresh noise only: batches with {ACTION_NOISE!r} "
                                 "(paired noise, reflow) need a flow policy")
            return self.head.loss(features, actions, batch[ACTION_IS_PAD], noise=batch[ACTION_NOISE])
        return self.head.loss(features, actions, batch[ACTION_IS_PAD])

    def fit_data(self, actions: torch.Tensor) -> None:
        """Shows the head every raw dataset action (N, Da) once before training (e.g. quantile bins for ar)."""
        if not self.config.discrete:
            actions = self.normalizer.normalize(ACTION, actions.float())
        self.head.fit_data(actions)

    def read(self, obs: Obs) -> Any:
        """Raw observation history -> what the backbone reads: the normalized state (B, n_obs, d); with
        images, ``{"state": that, <camera>: (B, n_obs, H, W, C) uint8 as given}`` (images are scaled by
        their encoder, never by the normalizer)."""
        if isinstance(obs, dict):
            missing = [k for k in (OBS, *self.config.images) if k not in obs]
            if missing:
                raise IlkitError(f"policy expects observations with {', '.join([OBS, *self.config.images])}; missing {', '.join(missing)}")
            return {"state": self._state(obs[OBS]), **{k: obs[k] for k in self.config.images}}
        if self.config.images:
            raise IlkitError(f"policy reads camera images ({', '.join(self.config.images)}); give it a dict observation")
        return self._state(obs)

    def _state(self, obs: torch.Tensor) -> torch.Tensor:
        z = self.normalizer.normalize(OBS, obs.float())
        if self.config.obs_dims is not None:
            z = z[..., self.config.obs_dims]
        return z

    def encode(self, obs: Obs) -> torch.Tensor:
        """Raw observation history (B, n_obs, *obs_shape), or the dict of state and images -> features (B, F)."""
        return self.backbone(self.read(obs))

    # ---- inference ----------------------------------------------------------------------------------
    @torch.no_grad()
    def predict_action_chunk(self, obs: Obs, generator: torch.Generator | None = None) -> torch.Tensor:
        """Raw obs history (B, n_obs, *obs_shape) (or the dict of state and images) -> raw action chunk (B, k, Da)."""
        return self._decode(self.head.predict(self.encode(obs), generator))

    @torch.no_grad()
    def sample(self, obs: Obs, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """Raw obs history (B, n_obs, *obs_shape) (or the dict of state and images) -> n raw chunks per row (B, n, k, Da)."""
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
    if config.images:
        backbone: nn.Module = VisionBackbone(config.images, config.obs_size, config.n_obs, config.hidden, config.depth, config.dropout,
                                             kind=config.encoder, feature_dim=config.image_features,
                                             crop=tuple(config.crop) if config.crop else None)
    else:
        backbone = MLPBackbone(config.n_obs * config.obs_size, config.hidden, config.depth, config.dropout)
    try:
        head = head_cls(backbone.out_dim, config.action_dim, config.chunk, config.action_choices, **config.head_kwargs)
    except TypeError as e:
        raise IlkitError(f"policy {config.head!r}: bad head option ({e})") from None
    return Policy(config, normalizer, backbone, head)

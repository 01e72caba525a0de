"""``flow``: flow matching with the linear (rectified) path (Lipman et al., 2023; Liu et al., 2023).

Training: x1 = the demo chunk, x0 ~ N(0, I), t ~ U[0, 1] (or logit-normal, ``time_sampling``),
x_t = t x1 + (1 - t) x0, and v_theta(x_t, t, s) is regressed onto x1 - x0. Sampling integrates
dx/dt = v_theta from t = 0 (noise) to t = 1 (an action chunk) with Euler (default, 10 steps) or the
midpoint rule; the number of steps can change at eval time without retraining. ``inpaint`` samples a
chunk with some steps fixed (real-time chunking, ``ilkit.execute.delay``). ``transport`` integrates from
given noise, and ``loss(..., noise=x0)`` trains on a fixed pairing of noise and chunk instead of fresh
noise: the two halves of reflow distillation (``ilkit.algos.distill``).
"""

from __future__ import annotations

from typing import Callable

import torch

from ilkit.policies.heads.base import Head, check_option, fill_padding, masked_mean
from ilkit.policies.heads.denoiser import Denoiser

Velocity = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (x (B, D), t (B,)) -> v (B, D)


def integrate(velocity: Velocity, x0: torch.Tensor, steps: int, method: str = "euler") -> torch.Tensor:
    """Integrates dx/dt = velocity(x, t) from t = 0 to 1 in ``steps`` equal steps (euler or midpoint)."""
    x, dt = x0, 1.0 / steps
    for i in range(steps):
        t = torch.full((x.shape[0],), i * dt, device=x.device, dtype=x.dtype)
        if method == "euler":
            x = x + dt * velocity(x, t)
        else:
            x_mid = x + 0.5 * dt * velocity(x, t)
            x = x + dt * velocity(x_mid, t + 0.5 * dt)
    return x


class FlowHead(Head):
    """Options: ``inference_steps`` (10), ``integrator`` (euler|midpoint), ``time_sampling``
    (uniform|logit-normal), ``hidden`` (256), ``depth`` (3) of the velocity network."""

    name = "flow"
    has_mode = False
    has_steps = True
    takes_noise = True

    def __init__(self, feature_dim: int, action_dim: int, chunk: int, choices: int | None = None, inference_steps: int = 10,
                 integrator: str = "euler", time_sampling: str = "uniform", hidden: int = 256, depth: int = 3) -> None:
        super().__init__(feature_dim, action_dim, chunk, choices)
        check_option(self.name, "inference_steps", inference_steps, isinstance(inference_steps, int) and inference_steps >= 1,
                     "use an integer >= 1")
        check_option(self.name, "integrator", integrator, integrator in ("euler", "midpoint"), "use euler or midpoint")
        check_option(self.name, "time_sampling", time_sampling, time_sampling in ("uniform", "logit-normal"),
                     "use uniform or logit-normal")
        self.inference_steps, self.integrator, self.time_sampling = int(inference_steps), integrator, time_sampling
        self.net = Denoiser(chunk * action_dim, feature_dim, hidden, depth)

    def loss(self, features, actions, is_pad, noise=None):
        """``noise`` (B, k, Da): the x0 paired with each chunk (a fixed coupling, as reflow trains on); None
        draws fresh noise."""
        B = actions.shape[0]
        x1 = fill_padding(actions, is_pad).flatten(1)  # (B, k*Da)
        x0 = torch.randn_like(x1) if noise is None else noise.reshape(x1.shape).to(x1.dtype)
        if self.time_sampling == "uniform":
            t = torch.rand(B, device=x1.device)
        else:
            t = torch.sigmoid(torch.randn(B, device=x1.device))  # logit-normal(0, 1): more weight mid-path
        xt = t[:, None] * x1 + (1 - t[:, None]) * x0
        err = (self.net(xt, t, features) - (x1 - x0)).pow(2).view(B, self.chunk, self.action_dim).mean(-1)  # (B, k)
        loss = masked_mean(err, is_pad)
        return loss, {"flow_mse": loss.item()}

    def sample(self, features, n, generator=None):
        return self._sample(features, n, generator)

    def inpaint(self, features: torch.Tensor, known: torch.Tensor, mask: torch.Tensor,
                generator: torch.Generator | None = None) -> torch.Tensor:
        """features (B, F), known (B, k, Da) normalized, mask (B, k) bool -> one chunk per row (B, k, Da) whose
        masked steps equal ``known`` exactly and whose other steps are sampled given them.

        Inpainting by replacement: before every network call the masked entries of the sample are set to
        the known chunk's point on the path at that time, t known + (1 - t) x0 with the sample's own noise
        x0, so the free steps are integrated against the frozen ones (simpler than Black et al.'s guidance
        with a soft mask, and exact on the frozen steps). With no step masked it equals ``predict``."""
        return self._sample(features, 1, generator, known, mask)[:, 0]

    def transport(self, features: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """features (B, F), noise x0 (B, k, Da) -> the chunk (B, k, Da) the sampler reaches from that noise in
        ``inference_steps`` steps: the deterministic map noise -> chunk that ``sample`` draws through."""
        return self._sample(features, 1, x0=noise.reshape(features.shape[0], -1))[:, 0]

    def _sample(self, features, n, generator=None, known=None, mask=None, x0=None):
        B = features.shape[0]
        feats = features.repeat_interleave(n, 0)  # (B*n, F)
        x = torch.randn((B * n, self.chunk * self.action_dim), generator=generator, device=features.device) if x0 is None else x0
        pin = _pinner(x, known, mask, n, self.action_dim)
        steps, dt = self.inference_steps, 1.0 / self.inference_steps
        # The times integrate() visits, so the features-and-time terms are computed once for all of them.
        t = torch.arange(steps, device=x.device, dtype=torch.float32) * dt
        if self.integrator == "euler":
            cond = self.net.condition(feats, t)
            for i in range(steps):
                x = pin(x, i * dt)
                x = x + dt * self.net.step(x, cond, i)
        else:
            cond = self.net.condition(feats, torch.stack([t, t + 0.5 * dt], 1).flatten())  # (2S,): t_i, t_i + dt/2
            for i in range(steps):
                x = pin(x, i * dt)
                x_mid = pin(x + 0.5 * dt * self.net.step(x, cond, 2 * i), (i + 0.5) * dt)
                x = x + dt * self.net.step(x_mid, cond, 2 * i + 1)
        return pin(x, 1.0).view(B, n, self.chunk, self.action_dim)


def _pinner(x0: torch.Tensor, known: torch.Tensor | None, mask: torch.Tensor | None, n: int,
            action_dim: int) -> Callable[[torch.Tensor, float], torch.Tensor]:
    """x (B*n, k*Da), t -> x with its masked entries on the straight path from the noise x0 to ``known``
    (at t = 1 exactly ``known``); the identity when nothing is masked."""
    if known is None or mask is None or not bool(mask.any()):
        return lambda x, t: x
    m = mask.repeat_interleave(n, 0).repeat_interleave(action_dim, 1)  # (B*n, k*Da)
    k1 = known.repeat_interleave(n, 0).flatten(1).to(x0.dtype)  # (B*n, k*Da)
    return lambda x, t: torch.where(m, k1 if t == 1.0 else t * k1 + (1 - t) * x0, x)

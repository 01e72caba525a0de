"""``diffusion``: DDPM training with a cosine noise schedule, DDIM sampling (Song et al., 2021).

Training: t ~ U{0..T-1}, x_t = sqrt(abar_t) x_0 + sqrt(1 - abar_t) eps; the network predicts eps
(``prediction="epsilon"``) or x_0 (``"sample"``) and is regressed onto it. Sampling: deterministic DDIM
(eta = 0) over ``inference_steps`` (default 10) of the T = 100 training steps, so the number of steps
can change at eval time without retraining. x_0 estimates are clipped to the normalized range [-1, 1].
``inpaint`` samples a chunk with some steps fixed (real-time chunking, ``ilkit.execute.delay``).
"""

from __future__ import annotations

import math

import torch

from ilkit.policies.heads.base import Head, check_option, fill_padding, masked_mean
from ilkit.policies.heads.denoiser import Denoiser


def cosine_alpha_bar(T: int, s: float = 0.008) -> torch.Tensor:
    """abar_t for t = 0..T-1 of the cosine schedule (Nichol & Dhariwal, 2021), betas capped at 0.999."""
    f = lambda t: math.cos((t / T + s) / (1 + s) * math.pi / 2) ** 2  # noqa: E731
    betas = torch.tensor([min(1 - f(t + 1) / f(t), 0.999) for t in range(T)], dtype=torch.float64)
    return torch.cumprod(1 - betas, 0).float()


class DiffusionHead(Head):
    """Options: ``train_steps`` (T, 100), ``inference_steps`` (10), ``prediction`` (sample = x0, the default:
    100% vs 91% for epsilon on bench multimodal at 10 DDIM steps; or epsilon),
    ``clip_sample`` (True), ``hidden`` (256), ``depth`` (3) of the denoiser."""

    name = "diffusion"
    has_mode = False
    has_steps = True

    def __init__(self, feature_dim: int, action_dim: int, chunk: int, choices: int | None = None, train_steps: int = 100,
                 inference_steps: int = 10, prediction: str = "sample", clip_sample: bool = True, hidden: int = 256,
                 depth: int = 3) -> None:
        super().__init__(feature_dim, action_dim, chunk, choices)
        check_option(self.name, "train_steps", train_steps, isinstance(train_steps, int) and train_steps >= 2, "use an integer >= 2")
        check_option(self.name, "inference_steps", inference_steps, 1 <= inference_steps <= train_steps, f"use 1..{train_steps}")
        check_option(self.name, "prediction", prediction, prediction in ("epsilon", "sample"), "use epsilon or sample")
        self.T, self.prediction, self.clip_sample = train_steps, prediction, bool(clip_sample)
        self.inference_steps = int(inference_steps)
        self.register_buffer("alpha_bar", cosine_alpha_bar(train_steps), persistent=False)
        self.net = Denoiser(chunk * action_dim, feature_dim, hidden, depth)

    def set_inference(self, *, deterministic=None, steps=None, temperature=None):
        if steps is not None and steps > self.T:
            check_option(self.name, "inference_steps", steps, False, f"at most the {self.T} training steps")
        super().set_inference(deterministic=deterministic, steps=steps, temperature=temperature)

    def loss(self, features, actions, is_pad):
        B = actions.shape[0]
        x0 = fill_padding(actions, is_pad).flatten(1)  # (B, k*Da)
        t = torch.randint(0, self.T, (B,), device=x0.device)
        eps = torch.randn_like(x0)
        ab = self.alpha_bar[t].unsqueeze(-1)
        xt = ab.sqrt() * x0 + (1 - ab).sqrt() * eps
        out = self.net(xt, t.float() / self.T, features)
        target = eps if self.prediction == "epsilon" else x0
        err = (out - target).pow(2).view(B, self.chunk, self.action_dim).mean(-1)  # (B, k)
        loss = masked_mean(err, is_pad)
        return loss, {"denoise_mse": loss.item()}

    def sample(self, features, n, generator=None):
        return self._sample(features, n, generator)

    def inpaint(self, features: torch.Tensor, known: torch.Tensor, mask: torch.Tensor,
                generator: torch.Generator | None = None) -> torch.Tensor:
        """features (B, F), known (B, k, Da) normalized, mask (B, k) bool -> one chunk per row (B, k, Da) whose
        masked steps equal ``known`` exactly and whose other steps are sampled given them.

        Inpainting by replacement: before every denoising step the masked entries of the sample are set to
        the known chunk noised to that step's level, sqrt(abar) known + sqrt(1 - abar) eps with the sample's
        own starting noise eps (DDIM is deterministic, so that is the noise it would carry). With no step
        masked it equals ``predict``."""
        return self._sample(features, 1, generator, known, mask)[:, 0]

    def _sample(self, features, n, generator=None, known=None, mask=None):
        B = features.shape[0]
        feats = features.repeat_interleave(n, 0)  # (B*n, F)
        x = torch.randn((B * n, self.chunk * self.action_dim), generator=generator, device=features.device)
        pinned = known is not None and mask is not None and bool(mask.any())
        if pinned:
            eps0 = x
            m = mask.repeat_interleave(n, 0).repeat_interleave(self.action_dim, 1)  # (B*n, k*Da)
            k0 = known.repeat_interleave(n, 0).flatten(1).to(x.dtype)  # (B*n, k*Da)
        steps = torch.linspace(self.T - 1, 0, self.inference_steps).round().long().tolist()
        cond = self.net.condition(feats, torch.tensor(steps, dtype=torch.float32, device=x.device) / self.T)
        ab = self.alpha_bar[steps].double().tolist() + [1.0]  # abar at each step, then 1 (the clean chunk)
        for i in range(len(steps)):
            a, a_prev = ab[i], ab[i + 1]
            if pinned:
                x = torch.where(m, math.sqrt(a) * k0 + math.sqrt(1 - a) * eps0, x)
            out = self.net.step(x, cond, i)
            x0 = (x - math.sqrt(1 - a) * out) / math.sqrt(a) if self.prediction == "epsilon" else out
            if self.clip_sample:
                x0 = x0.clamp(-1, 1)
            # DDIM, eta = 0: x' = sqrt(abar') x0 + sqrt(1 - abar') eps with eps = (x - sqrt(abar) x0) / sqrt(1 - abar),
            # folded into x' = c_x x + c_0 x0.
            c_x = math.sqrt((1 - a_prev) / (1 - a))
            x = torch.add(x * c_x, x0, alpha=math.sqrt(a_prev) - c_x * math.sqrt(a))
        if pinned:
            x = torch.where(m, k0, x)
        return x.view(B, n, self.chunk, self.action_dim)

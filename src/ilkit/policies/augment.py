"""Image augmentation for training: ``RandomCrop`` and ``ColorJitter``, random in ``.train()`` and
deterministic in ``.eval()`` (centre crop; no jitter), so the same module runs in training and rollouts.

Both take channels-last batches (N, H, W, C), uint8 (0..255) or float in [0, 1], as datasets store
images; random draws come from torch's global generator (``torch.manual_seed`` makes them repeatable).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from ilkit.errors import IlkitError


def to_unit_float(images: torch.Tensor) -> torch.Tensor:
    """uint8 (0..255) -> float in [0, 1]; a float tensor is returned as it is (assumed already in [0, 1])."""
    if images.dtype == torch.uint8:
        return images.float() / 255.0
    if not images.is_floating_point():
        raise IlkitError(f"images must be uint8 (0..255) or float in [0, 1], got dtype {images.dtype}")
    return images


class RandomCrop(nn.Module):
    """(N, H, W, C) -> (N, h, w, C): an independent random crop per image in training, the centre crop in
    eval, so the output shape is the same in both. Works on uint8 and float. A crop bigger than the
    image is a one-line ``IlkitError``."""

    def __init__(self, crop_shape: Sequence[int]) -> None:
        super().__init__()
        if len(crop_shape) != 2 or min(crop_shape) < 1:
            raise IlkitError(f"crop must be (h, w) with h, w >= 1, got {tuple(crop_shape)}")
        self.crop_shape = (int(crop_shape[0]), int(crop_shape[1]))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        N, H, W, _ = images.shape
        h, w = self.crop_shape
        if h > H or w > W:
            raise IlkitError(f"crop ({h}, {w}) is bigger than the images ({H}, {W}): use a crop of at most ({H}, {W})")
        if not self.training:
            top, left = (H - h) // 2, (W - w) // 2
            return images[:, top:top + h, left:left + w]
        dev = images.device
        top = torch.randint(0, H - h + 1, (N, 1, 1), device=dev)
        left = torch.randint(0, W - w + 1, (N, 1, 1), device=dev)
        rows = top + torch.arange(h, device=dev).view(1, h, 1)  # (N, h, 1)
        cols = left + torch.arange(w, device=dev).view(1, 1, w)  # (N, 1, w)
        return images[torch.arange(N, device=dev).view(N, 1, 1), rows, cols]  # (N, h, w, C)


GRAY = (0.299, 0.587, 0.114)
"""Luma weights of R, G, B (ITU-R 601), for contrast, saturation and hue."""
RGB_TO_YIQ = ((0.299, 0.587, 0.114), (0.596, -0.274, -0.322), (0.211, -0.523, 0.312))


class ColorJitter(nn.Module):
    """Random brightness, contrast, saturation and hue per image, in training only (identity in eval).

    Factors are drawn per image from torch's global generator: brightness, contrast, saturation
    scale by U[1 - a, 1 + a]; hue rotates the chroma plane of YIQ by U[-hue, hue] of a full turn (close
    to torchvision's HSV hue shift, without the HSV round trip). Applied in that fixed order, each
    result clamped to [0, 1]. Input (N, H, W, C) uint8 or [0, 1] float; output float in [0, 1].
    Saturation and hue need C = 3 (RGB); brightness and contrast work for any C.
    """

    def __init__(self, brightness: float = 0.0, contrast: float = 0.0, saturation: float = 0.0, hue: float = 0.0) -> None:
        super().__init__()
        for name, value in (("brightness", brightness), ("contrast", contrast), ("saturation", saturation)):
            if not 0.0 <= value <= 1.0:
                raise IlkitError(f"jitter {name}={value!r}: use a number in [0, 1] (0 turns it off)")
        if not 0.0 <= hue <= 0.5:
            raise IlkitError(f"jitter hue={hue!r}: use a number in [0, 0.5] (a fraction of the colour wheel)")
        self.brightness, self.contrast, self.saturation, self.hue = float(brightness), float(contrast), float(saturation), float(hue)
        yiq = torch.tensor(RGB_TO_YIQ)
        self.register_buffer("rgb_to_yiq", yiq, persistent=False)
        self.register_buffer("yiq_to_rgb", torch.linalg.inv(yiq), persistent=False)
        self.register_buffer("gray", torch.tensor(GRAY), persistent=False)

    @property
    def needs_rgb(self) -> bool:
        return self.saturation > 0 or self.hue > 0

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = to_unit_float(images)
        if not self.training:
            return x
        N, _, _, C = x.shape
        if self.needs_rgb and C != 3:
            raise IlkitError(f"jitter saturation/hue need RGB images (3 channels), got {C}: set them to 0")
        factor = lambda a: 1.0 + a * (2.0 * torch.rand(N, 1, 1, 1, device=x.device) - 1.0)  # noqa: E731
        if self.brightness > 0:
            x = (x * factor(self.brightness)).clamp(0, 1)
        if self.contrast > 0:
            luma = self.luma(x).mean(dim=(1, 2, 3), keepdim=True)  # (N, 1, 1, 1)
            x = ((x - luma) * factor(self.contrast) + luma).clamp(0, 1)
        if self.saturation > 0:
            luma = self.luma(x)  # (N, H, W, 1)
            x = ((x - luma) * factor(self.saturation) + luma).clamp(0, 1)
        if self.hue > 0:
            theta = 2 * math.pi * self.hue * (2.0 * torch.rand(N, device=x.device) - 1.0)
            cos, sin, one, zero = theta.cos(), theta.sin(), torch.ones_like(theta), torch.zeros_like(theta)
            rot = torch.stack([one, zero, zero, zero, cos, -sin, zero, sin, cos], -1).view(N, 3, 3)
            mix = self.yiq_to_rgb @ rot @ self.rgb_to_yiq  # (N, 3, 3): RGB -> YIQ, rotate I/Q, back
            x = torch.einsum("nhwc,ndc->nhwd", x, mix).clamp(0, 1)
        return x

    def luma(self, x: torch.Tensor) -> torch.Tensor:
        """(N, H, W, C) -> (N, H, W, 1): luma for RGB, the channel mean otherwise."""
        if x.shape[-1] == 3:
            return (x * self.gray).sum(-1, keepdim=True)
        return x.mean(-1, keepdim=True)

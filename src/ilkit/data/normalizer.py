"""Per-key normalization fitted on a dataset and saved inside every checkpoint.

``x_norm = (x - shift) / scale`` with, per key, a mode:
  - ``min_max``  (default for actions): maps the data range to [-1, 1]
  - ``mean_std`` (default for observations): zero mean, unit variance
  - ``identity``: unchanged (discrete actions)
A dimension the data never varies (spread below 1e-6) is a constant: it gets scale 0, normalizes to 0
whatever comes in and unnormalizes to its value exactly. A policy can then neither read it nor drift
on it. (Meta-World reach's gripper effort is always 0 in the demos. With scale 1, a policy's small
output errors there closed the gripper, moved an input it had never seen move, and fed back.)
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from ilkit.errors import IlkitError

MODES = ("min_max", "mean_std", "identity")
_EPS = 1e-6


class Normalizer:
    """Holds (mode, shift, scale) per key; ``normalize``/``unnormalize`` broadcast over leading dims."""

    def __init__(self, stats: dict[str, tuple[str, np.ndarray, np.ndarray]]) -> None:
        for key, (mode, _, _) in stats.items():
            if mode not in MODES:
                raise IlkitError(f"normalizer key {key!r}: mode {mode!r} is not one of {', '.join(MODES)}")
        self.stats = {k: (m, np.asarray(s, np.float32), np.asarray(c, np.float32)) for k, (m, s, c) in stats.items()}
        for key, (_, shift, scale) in self.stats.items():
            if shift.shape != scale.shape or not (np.all(np.isfinite(shift)) and np.all(np.isfinite(scale)) and np.all(scale >= 0)):
                raise IlkitError(f"normalizer key {key!r}: shift and scale need one shape and finite values, scale >= 0 "
                                 f"(got shapes {shift.shape} and {scale.shape})")
        self._torch: dict[tuple[str, torch.device], tuple[torch.Tensor, ...]] = {}

    @classmethod
    def fit(cls, arrays: dict[str, np.ndarray], modes: dict[str, str]) -> "Normalizer":
        """Fits each key's statistics over its first axis (steps)."""
        stats = {}
        for key, mode in modes.items():
            x = np.asarray(arrays[key], dtype=np.float64).reshape(len(arrays[key]), -1)
            if mode == "min_max":
                lo, hi = x.min(0), x.max(0)
                shift, scale = (hi + lo) / 2, (hi - lo) / 2
            elif mode == "mean_std":
                shift, scale = x.mean(0), x.std(0)
            elif mode == "identity":
                shift, scale = np.zeros(x.shape[1]), np.ones(x.shape[1])
            else:
                raise IlkitError(f"normalizer key {key!r}: mode {mode!r} is not one of {', '.join(MODES)}")
            scale = np.where(scale < _EPS, 0.0, scale)
            shape = np.asarray(arrays[key]).shape[1:]
            stats[key] = (mode, shift.reshape(shape), scale.reshape(shape))
        return cls(stats)

    def _get(self, key: str, device: torch.device) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """shift, scale and 1/scale (0 where scale is 0: a constant dimension) as tensors on ``device``."""
        if key not in self.stats:
            raise IlkitError(f"normalizer has no statistics for {key!r} (it has {', '.join(self.stats)})")
        if (key, device) not in self._torch:
            _, shift, scale = self.stats[key]
            inverse = np.divide(1.0, scale, out=np.zeros_like(scale), where=scale != 0)
            self._torch[(key, device)] = tuple(torch.as_tensor(a, device=device) for a in (shift, scale, inverse))
        return self._torch[(key, device)]

    def normalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        shift, _, inverse = self._get(key, x.device)
        return (x - shift) * inverse

    def unnormalize(self, key: str, x: torch.Tensor) -> torch.Tensor:
        shift, scale, _ = self._get(key, x.device)
        return x * scale + shift

    def to_json(self) -> dict[str, Any]:
        return {k: {"mode": m, "shift": s.tolist(), "scale": c.tolist()} for k, (m, s, c) in self.stats.items()}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> "Normalizer":
        try:
            return cls({k: (v["mode"], np.array(v["shift"], np.float32), np.array(v["scale"], np.float32)) for k, v in d.items()})
        except (KeyError, TypeError, AttributeError) as e:
            raise IlkitError(f"normalizer in config.json is malformed (missing {e})") from None
        except ValueError as e:
            raise IlkitError(f"normalizer in config.json is malformed ({e})") from None

"""Batch samplers that mix demonstrations and corrections: ``(batch_size, generator) -> indices``.

The trainer (``algos/bc.py``) draws every batch through a sampler, so mixing is only a choice of
indices over one pooled set of windows. Each window (= step) carries the source of its episode.

Specs (``--sampler``):

    uniform          every step equally likely (pooled buffers: rare corrections stay rare)
    balanced:p       a fraction p of each batch from the corrections buffer, the rest from the demos
    iwr              intervention weighted regression: steps with source ``intervention`` carry half
                     the mass, everything else the other half (Mandlekar et al., 2020)
    weights:S=W,...  per-source loss weights, e.g. ``weights:expert=1,policy=3``

Loss weights are implemented by weighted sampling: drawing step i with probability w_i / sum(w) and
averaging the plain loss has the same expectation as averaging w_i * loss_i / mean(w) over uniform
draws, so ``weights:`` is a per-source loss weighting in expectation (with lower variance for rare
heavy sources, because they are seen more often instead of scaled up).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from ilkit.data.schema import SOURCES
from ilkit.errors import IlkitError

CORRECTION_SOURCES = ("policy", "intervention")


class WeightedSampler:
    """Draws steps with probability proportional to a per-step weight (all weights >= 0, some > 0)."""

    def __init__(self, weights: np.ndarray) -> None:
        w = np.asarray(weights, dtype=np.float64)
        if w.ndim != 1 or len(w) == 0 or np.any(w < 0) or w.sum() <= 0:
            raise IlkitError("sampler weights must be a non-empty 1-D array of non-negative numbers, not all zero")
        self.probs = torch.from_numpy(w / w.sum())

    def __call__(self, batch_size: int, generator: torch.Generator) -> torch.Tensor:
        return torch.multinomial(self.probs, batch_size, replacement=True, generator=generator)


class BalancedSampler:
    """Each batch takes ``round(p * B)`` steps from group ``True`` (corrections) and the rest from ``False``.

    When one group is empty, the whole batch comes from the other (round 0 has no corrections yet).
    """

    def __init__(self, in_group: np.ndarray, p: float) -> None:
        if not 0.0 <= p <= 1.0:
            raise IlkitError(f"--sampler balanced:{p}: the fraction p must be in [0, 1]")
        mask = np.asarray(in_group, dtype=bool)
        self.group = torch.from_numpy(np.flatnonzero(mask))
        self.rest = torch.from_numpy(np.flatnonzero(~mask))
        self.p = p

    def __call__(self, batch_size: int, generator: torch.Generator) -> torch.Tensor:
        if len(self.group) == 0 or len(self.rest) == 0:
            pool = self.group if len(self.group) else self.rest
            return pool[torch.randint(0, len(pool), (batch_size,), generator=generator)]
        n = int(round(self.p * batch_size))
        a = self.group[torch.randint(0, len(self.group), (n,), generator=generator)]
        b = self.rest[torch.randint(0, len(self.rest), (batch_size - n,), generator=generator)]
        return torch.cat([a, b])


def split_specs(text: str) -> list[str]:
    """'uniform,weights:expert=1,policy=3,iwr' -> ['uniform', 'weights:expert=1,policy=3', 'iwr']: a list
    of sampler specs, where a ``SOURCE=W`` piece belongs to the ``weights:`` spec before it."""
    specs: list[str] = []
    for piece in (p.strip() for p in text.split(",")):
        if specs and "=" in piece and ":" not in piece and specs[-1].startswith("weights:"):
            specs[-1] += "," + piece
        elif piece:
            specs.append(piece)
    return specs


def make_sampler(spec: str, sources: Sequence[str] | np.ndarray) -> WeightedSampler | BalancedSampler:
    """Builds the sampler named by ``spec`` over steps whose episode sources are ``sources`` (N,)."""
    src = np.asarray(sources)
    if len(src) == 0:
        raise IlkitError("sampler: no steps to sample from")
    name, _, arg = spec.partition(":")
    if name == "uniform" and not arg:
        return WeightedSampler(np.ones(len(src)))
    if name == "balanced":
        try:
            p = float(arg)
        except ValueError:
            raise IlkitError(f"--sampler {spec!r}: balanced needs a fraction, e.g. balanced:0.5") from None
        return BalancedSampler(np.isin(src, CORRECTION_SOURCES), p)
    if name == "iwr" and not arg:
        inter = src == "intervention"
        n_int, n_rest = int(inter.sum()), int((~inter).sum())
        if n_int == 0 or n_rest == 0:
            return WeightedSampler(np.ones(len(src)))
        # Each group gets half of the probability mass, spread evenly over its steps.
        return WeightedSampler(np.where(inter, 0.5 / n_int, 0.5 / n_rest))
    if name == "weights" and arg:
        table: dict[str, float] = {}
        for item in arg.split(","):
            key, eq, value = item.partition("=")
            if not eq or key not in SOURCES:
                raise IlkitError(f"--sampler {spec!r}: expected SOURCE=WEIGHT with SOURCE in {', '.join(SOURCES)}")
            try:
                table[key] = float(value)
            except ValueError:
                raise IlkitError(f"--sampler {spec!r}: weight {value!r} is not a number") from None
        w = np.array([table.get(s, 1.0) for s in src])
        if w.sum() <= 0 or np.any(w < 0):
            raise IlkitError(f"--sampler {spec!r}: weights must be >= 0 and leave some steps with weight > 0")
        return WeightedSampler(w)
    raise IlkitError(f"--sampler {spec!r}: use uniform, balanced:P, iwr, or weights:SOURCE=W,...")

"""Ensembles: N policies of one head, trained on the same data from different seeds, acting as one.

    predict_action_chunk(obs)  combine="mean": the members' mean chunk (discrete: per-element vote)
                               combine="mixture": one member's chunk, a member drawn per row and query
    sample(obs, n)             n draws, each from a uniformly drawn member (the ensemble's mixture)
    disagreement(obs)          (B,) spread of the members' chunks: an uncertainty signal, e.g. for gates

``mean`` suits point-estimate heads (mse): averaging members trained from different seeds cancels part
of each one's own generalisation error. Averaging draws of a multimodal head would average its modes,
so every other head defaults to ``mixture``. Saved as ``RUN/config.json`` (with an ``ensemble``
section) beside ``RUN/member-0/``, ``RUN/member-1/``, ... , each an ordinary checkpoint.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import nn

from ilkit.errors import IlkitError
from ilkit.policies.policy import ActsThroughController, Policy

COMBINES = ("mean", "mixture")


def default_combine(head: str) -> str:
    """``mean`` for the point-estimate head, ``mixture`` for every head that models a distribution."""
    return "mean" if head == "mse" else "mixture"


class Ensemble(ActsThroughController, nn.Module):
    """Members share one PolicyConfig shape (obs, actions, chunk, head); the first member's config is the ensemble's."""

    def __init__(self, members: Sequence[Policy], combine: str | None = None) -> None:
        super().__init__()
        if not members:
            raise IlkitError("an ensemble needs at least one member")
        first = members[0].config
        for i, m in enumerate(members[1:], 1):
            c = m.config
            if (c.head, c.obs_shape, c.action_dim, c.action_choices, c.chunk, c.n_obs) != (
                    first.head, first.obs_shape, first.action_dim, first.action_choices, first.chunk, first.n_obs):
                raise IlkitError(f"ensemble member {i} ({c.head}, chunk {c.chunk}) does not match member 0 "
                                 f"({first.head}, chunk {first.chunk}): members must share head and shapes")
        combine = combine or default_combine(first.head)
        if combine not in COMBINES:
            raise IlkitError(f"ensemble combine {combine!r}: use {' or '.join(COMBINES)}")
        self.members = nn.ModuleList(members)
        self.config = first
        self.combine = combine
        self._controller = None

    def __len__(self) -> int:
        return len(self.members)

    @torch.no_grad()
    def predict_action_chunk(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Raw obs history (B, n_obs, *obs_shape) -> raw action chunk (B, k, Da)."""
        if self.combine == "mixture":  # only the drawn member runs, on its own rows
            pick = torch.randint(0, len(self.members), (obs.shape[0],), generator=generator)
            out: torch.Tensor | None = None
            for i in pick.unique().tolist():
                part = self.members[i].predict_action_chunk(obs[pick == i], generator)
                if out is None:
                    out = part.new_empty((obs.shape[0], *part.shape[1:]))
                out[pick == i] = part
            assert out is not None, "predict_action_chunk needs at least one observation"
            return out
        chunks = torch.stack([m.predict_action_chunk(obs, generator) for m in self.members])  # (N, B, k, Da)
        if self.config.discrete:
            return chunks.mode(dim=0).values  # per-element majority vote (ties: the smallest choice)
        return chunks.mean(dim=0)

    @torch.no_grad()
    def sample(self, obs: torch.Tensor, n: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """n draws per row (B, n, k, Da), each from a uniformly drawn member."""
        draws = torch.stack([m.sample(obs, n, generator) for m in self.members])  # (N, B, n, k, Da)
        pick = torch.randint(0, len(self.members), draws.shape[1:3], generator=generator)  # (B, n)
        rows = torch.arange(draws.shape[1]).unsqueeze(1).expand_as(pick)
        cols = torch.arange(draws.shape[2]).unsqueeze(0).expand_as(pick)
        return draws[pick, rows, cols]

    @torch.no_grad()
    def disagreement(self, obs: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """(B,) members' spread: mean over chunk and action of the std across members (discrete: the
        fraction of members whose choice differs from the vote)."""
        chunks = torch.stack([m.predict_action_chunk(obs, generator) for m in self.members])
        if self.config.discrete:
            return (chunks != chunks.mode(dim=0).values).float().mean(dim=(0, 2, 3))
        return chunks.std(dim=0, unbiased=False).mean(dim=(1, 2))

    def set_inference(self, *, deterministic: bool | None = None, steps: int | None = None,
                      temperature: float | None = None) -> None:
        for m in self.members:
            m.set_inference(deterministic=deterministic, steps=steps, temperature=temperature)

    def num_params(self) -> int:
        return sum(m.num_params() for m in self.members)

"""The demonstrations' support: how far a state lies from the nearest demonstration state.

``shift_report`` measures rollouts against it: the share of visited steps outside, and when failed
episodes first left (what ``ilkit eval --shift`` and every DAgger round report).

``Support.fit`` standardizes the demonstrations' observations per dimension (images left out: the state
part of pixel observations) and indexes them. A state's distance is the Euclidean distance to its nearest
demonstration state in those units. The support threshold is fitted on held-out demonstrations: every
``holdout``-th episode is held out, its states' distances to the other episodes are measured, and the
``quantile`` of those is the threshold, so about 1 - quantile of genuine demonstration states would fall
outside. Beyond ``exact_limit`` indexed states the search runs in a random projection to
``projection_dim`` dimensions (a Johnson-Lindenstrauss sketch: distances approximate).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from ilkit.errors import IlkitError


def _state_part(obs: Any) -> np.ndarray:
    if isinstance(obs, dict):
        obs = obs["state"] if "state" in obs else obs["observation.state"]
    obs = np.asarray(obs, np.float64)
    return obs.reshape(len(obs), int(np.prod(obs.shape[1:])))


def nearest_distance(z: np.ndarray, known: np.ndarray, block: int = 4_000_000) -> np.ndarray:
    """(T,) Euclidean distance from each row of ``z`` (T, D) to its nearest row of ``known`` (N, D), in blocks."""
    out = np.empty(len(z))
    kk = (known * known).sum(1)
    step = max(1, block // max(1, len(known)))
    for s in range(0, len(z), step):
        q = z[s:s + step]
        d2 = (q * q).sum(1)[:, None] - 2 * q @ known.T + kk[None, :]
        out[s:s + step] = np.sqrt(np.maximum(d2.min(1), 0.0))
    return out


@dataclass
class Support:
    """The demonstrations' states, standardized and indexed, with the fitted support threshold."""

    mean: np.ndarray
    std: np.ndarray
    known: np.ndarray
    threshold: float
    projection: np.ndarray | None = None
    """(D, d) random projection used beyond ``exact_limit`` states; None: exact search."""

    @classmethod
    def fit(cls, obs: Any, episode: Sequence[int], *, holdout: int = 5, quantile: float = 0.95,
            exact_limit: int = 50_000, projection_dim: int = 16, seed: int = 0) -> "Support":
        """From demonstration observations (N, ...) (or their dict) and each step's episode (N,)."""
        x = _state_part(obs)
        episode = np.asarray(episode)
        if len(x) != len(episode) or len(x) == 0:
            raise IlkitError(f"shift: {len(x)} demonstration states and {len(episode)} episode ids; need as many, > 0")
        if not 0 < quantile < 1 or holdout < 2:
            raise IlkitError(f"shift: quantile must be in (0, 1) and holdout >= 2, got {quantile}, {holdout}")
        mean, std = x.mean(0), x.std(0)
        std = np.where(std > 1e-8, std, 1.0)
        z = (x - mean) / std
        proj = None
        if len(z) > exact_limit and z.shape[1] > projection_dim:
            rng = np.random.default_rng(seed)
            proj = rng.standard_normal((z.shape[1], projection_dim)) / np.sqrt(projection_dim)
            z = z @ proj
        eps = np.unique(episode)
        if len(eps) < 2:
            raise IlkitError("shift: the support threshold needs demonstrations of at least 2 episodes")
        held = np.isin(episode, eps[:: holdout] if len(eps) >= holdout else eps[:1])
        threshold = float(np.quantile(nearest_distance(z[held], z[~held]), quantile))
        return cls(mean, std, z, threshold, proj)

    @classmethod
    def from_dataset(cls, dataset: Any, **kwargs: Any) -> "Support":
        """``fit`` on every committed episode of an ``ilkit.data.Dataset`` (its state columns; images unread)."""
        eps = [dataset.load_episode(i, images=False) for i in range(len(dataset.episodes))]
        if not eps:
            raise IlkitError(f"shift: dataset {dataset.root} has no episodes")
        return cls.fit(np.concatenate([e.obs for e in eps]), np.concatenate([np.full(len(e.obs), i) for i, e in enumerate(eps)]),
                       **kwargs)

    def distance(self, obs: Any) -> np.ndarray:
        """(T,) distance of each state of ``obs`` (T, ...) to the nearest demonstration state."""
        x = _state_part(obs)
        if x.shape[1] != len(self.mean):
            raise IlkitError(f"shift: states of {x.shape[1]} numbers against demonstrations of {len(self.mean)}")
        z = (x - self.mean) / self.std
        if self.projection is not None:
            z = z @ self.projection
        return nearest_distance(z, self.known)


@dataclass
class ShiftReport:
    """What ``--shift`` adds to an evaluation's JSON."""

    out_of_support_fraction: float
    """Fraction of all visited steps farther than the threshold from every demonstration state."""
    first_exit_step_median: float | None
    """Median over failed episodes of the first step outside the support (None: no failed episode left it)."""
    distance_quantiles: dict[str, float]
    threshold: float
    failed_left_support: float | None = None
    """Fraction of failed episodes that left the support at some step (None: no failure)."""
    per_episode: list[dict[str, Any]] = field(default_factory=list)
    """``seed``, ``success``, ``first_exit`` (None: never left) per episode."""


def shift_report(support: Support, episodes: Sequence[Any]) -> tuple[ShiftReport, list[np.ndarray]]:
    """The report over rollout ``episodes`` (``EpisodeResult``s), and each episode's (T,) distances."""
    dists = [support.distance(ep.obs) for ep in episodes]
    allv = np.concatenate(dists) if dists else np.zeros(0)
    if not len(allv):
        raise IlkitError("shift: no visited states to measure")
    per, exits = [], []
    for ep, d in zip(episodes, dists):
        out = np.flatnonzero(d > support.threshold)
        first = int(out[0]) if len(out) else None
        per.append({"seed": int(ep.seed), "success": bool(ep.success), "first_exit": first})
        if not ep.success:
            exits.append(first)
    failed_exits = [e for e in exits if e is not None]
    report = ShiftReport(
        out_of_support_fraction=float((allv > support.threshold).mean()),
        first_exit_step_median=float(np.median(failed_exits)) if failed_exits else None,
        distance_quantiles={f"q{int(100 * q)}": float(np.quantile(allv, q)) for q in (0.5, 0.9, 0.99)},
        threshold=support.threshold,
        failed_left_support=len(failed_exits) / len(exits) if exits else None,
        per_episode=per)
    return report, dists

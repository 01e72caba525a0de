"""Plain DAgger's query rules: which visited states of a learner rollout the expert is asked to label.

``--query`` picks one:
  - ``all``: every visited state (DAgger as in Ross et al.).
  - ``disagreement:Q``: where the previous round's ``train_seeds`` policies (deterministic) disagree by
    more than Q (EnsembleDAgger-style). Disagreement is high where the learner has seen nothing, and also
    where the demonstrations themselves waver between near-equal choices, so it pays for both.
    ``ensemble:Q`` is its old name: ``QueryConfig`` still reads it, with a one-line deprecation warning,
    until the next release.
  - ``novelty:R``: where the state is new to the learner: farther than R (Euclidean, in the driving
    policy's own normalized observation) from every state it was trained on and from every state asked
    earlier in the round. A rollout that stays near its data costs nothing; one that drifts off pays
    about one label per R it travels there. Label-free: it reads only the learner's own data.

An asker is built once per round and called once per committed rollout, in order; ``novelty`` remembers
what it asked, so the second rollout of a round does not pay again for the first one's new states.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from ilkit.errors import IlkitError
from ilkit.policies.ensemble import Ensemble
from ilkit.policies.policy import Policy

QUERY_KINDS = ("disagreement", "novelty")
"""The query rules (``QueryConfig.kind``); the old name ``ensemble`` is read as ``disagreement`` there."""


class Asker(Protocol):
    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """(T, *obs_shape) visited observations of one rollout -> (T,) True where the expert is asked."""
        ...


class EnsembleAsker:
    """``disagreement:Q``: asks where the members' disagreement on the state (with its history) exceeds ``threshold``."""

    def __init__(self, ensemble: Ensemble, threshold: float) -> None:
        self.ensemble, self.threshold = ensemble, threshold

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        n = self.ensemble.config.n_obs
        idx = np.clip(np.arange(len(obs))[:, None] + np.arange(1 - n, 1)[None, :], 0, None)  # each step's history, start padded
        return self.ensemble.disagreement(torch.from_numpy(np.asarray(obs)[idx]).float()).numpy() > self.threshold


class NoveltyCover:
    """The states known to the learner: those it was trained on, then each added one. A state is novel when it
    is farther than ``radius`` from all of them, in ``policy``'s normalized observation (the dimensions it
    reads). HG-DAgger's novelty gate (``AutoGate(novelty=...)``) asks it one state at a time."""

    def __init__(self, policy: Policy, known_obs: np.ndarray, radius: float, option: str = "--query novelty") -> None:
        if len(policy.config.obs_shape) != 1:
            raise IlkitError(f"{option} {radius}: needs vector observations, not shape {tuple(policy.config.obs_shape)}")
        self.policy, self.radius = policy, radius
        self.known = self.read(known_obs)
        self.pending: list[np.ndarray] = []

    def read(self, obs: np.ndarray) -> np.ndarray:
        """(T, D) raw observations -> (T, D') what the policy's backbone reads, as float64."""
        x = torch.from_numpy(np.array(obs, dtype=np.float32)).reshape(len(obs), 1, -1)
        return self.policy.read(x).reshape(len(obs), -1).double().numpy()

    def novel(self, obs: np.ndarray) -> bool:
        """Whether one raw observation is farther than ``radius`` from every known state."""
        if self.pending:
            self.known, self.pending = np.concatenate([self.known, *self.pending]), []
        return bool(novel_states(self.read(np.asarray(obs)[None]), self.known, self.radius)[0])

    def add(self, obs: np.ndarray) -> None:
        """Counts one raw observation as known from now on."""
        self.pending.append(self.read(np.asarray(obs)[None]))


class NoveltyAsker(NoveltyCover):
    """Asks where a state is farther than ``radius`` from every state known so far: the training data's,
    then each asked one."""

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        z = self.read(obs)
        mask = novel_states(z, self.known, self.radius)
        self.known = np.concatenate([self.known, z[mask]])
        return mask


def nearest_known(z: np.ndarray, known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each row of ``z`` (T, D): the squared distance to its nearest row of ``known`` (N, D), and that row's
    index (inf and -1 where ``known`` is empty), in blocks of ``known`` rows."""
    nearest, which = np.full(len(z), np.inf), np.full(len(z), -1)
    step = max(1, 2_000_000 // max(1, z.size))  # known rows per block: a (T, step, D) difference of at most ~16 MB
    for start in range(0, len(known), step):
        d2 = ((z[:, None, :] - known[None, start:start + step, :]) ** 2).sum(-1)
        arg = d2.argmin(1)
        best = d2[np.arange(len(z)), arg]
        closer = best < nearest
        nearest[closer], which[closer] = best[closer], start + arg[closer]
    return nearest, which


def novel_states(z: np.ndarray, known: np.ndarray, radius: float) -> np.ndarray:
    """(T,) True at each state of ``z`` (T, D), in order, that is farther than ``radius`` from every row of
    ``known`` (N, D) and from every earlier state of ``z`` marked True (a greedy cover of the new part)."""
    nearest, _ = nearest_known(z, known)
    mask = np.zeros(len(z), dtype=bool)
    r2 = radius * radius
    for t in range(len(z)):
        if nearest[t] > r2:
            mask[t] = True
            nearest = np.minimum(nearest, ((z - z[t]) ** 2).sum(1))
    return mask

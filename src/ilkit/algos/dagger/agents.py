"""Agents for DAgger rollouts: a beta-mixture of learner and expert, and a gated learner.

Both ask the learner (through its controller and executor, like every policy rollout) and the expert
at every visited state, so the expert's label is known at every step whoever acts. They publish
per-step extras that ``run_episodes`` stores with each episode:

    learner_action (B, Da)   what the learner proposed
    expert_action  (B, Da)   the expert's label at the same state
    expert_acted   (B,)      True where the expert's action was executed
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ilkit.algos.dagger.gates import Gate
from ilkit.envs.spaces import obs_at
from ilkit.rollout.runner import ExpertAgent, PolicyAgent


class _Both:
    """Queries learner and expert for all active slots and records both."""

    def __init__(self, learner: PolicyAgent, expert: ExpertAgent) -> None:
        self.learner, self.expert = learner, expert
        self.step_extras: dict[str, np.ndarray] = {}

    def _both(self, obs: np.ndarray, active: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        la = self.learner.act(obs, active)
        ea = self.expert.act(obs, active).astype(la.dtype)
        return la, ea

    def _publish(self, la: np.ndarray, ea: np.ndarray, use_expert: np.ndarray) -> np.ndarray:
        self.step_extras = {"learner_action": la, "expert_action": ea, "expert_acted": use_expert.copy()}
        return np.where(use_expert[:, None], ea, la)


class MixtureAgent(_Both):
    """Executes the expert's action with probability ``beta`` at each step, else the learner's (DAgger)."""

    def __init__(self, learner: PolicyAgent, expert: ExpertAgent, beta: float) -> None:
        super().__init__(learner, expert)
        self.beta = float(beta)
        self.rngs: list[np.random.Generator] = [np.random.default_rng(0) for _ in expert.experts]

    def reset(self, slot: int, seed: int) -> None:
        self.learner.reset(slot, seed)
        self.expert.reset(slot, seed)
        self.rngs[slot] = np.random.default_rng([seed, 7])  # coin flips seeded per episode

    def act(self, obs: np.ndarray, active: np.ndarray) -> np.ndarray:
        la, ea = self._both(obs, active)
        coin = np.array([self.rngs[i].uniform() < self.beta if active[i] else False for i in range(len(active))])
        return self._publish(la, ea, coin)


class GatedAgent(_Both):
    """The learner drives; each slot's gate decides when the expert takes over and hands back (HG-DAgger)."""

    def __init__(self, learner: PolicyAgent, expert: ExpertAgent, make_gate: Callable[[], Gate]) -> None:
        super().__init__(learner, expert)
        self.gates = [make_gate() for _ in expert.experts]

    def reset(self, slot: int, seed: int) -> None:
        self.learner.reset(slot, seed)
        self.expert.reset(slot, seed)
        self.gates[slot].reset()

    def act(self, obs: np.ndarray, active: np.ndarray) -> np.ndarray:
        la, ea = self._both(obs, active)
        take = np.array([bool(self.gates[i].update(obs_at(obs, i), la[i], ea[i])) if active[i] else False for i in range(len(active))])
        return self._publish(la, ea, take)

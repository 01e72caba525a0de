"""Scout: a sampling head whose noise is held for a whole episode instead of drawn afresh at every query.

Runs an ``ilkit`` command (usually ``bench dagger``) with the controller patched so that each env's policy
queries all start from one random stream, seeded by that episode's seed: ``mdn`` then picks its component
with the same uniform draw and adds the same Gaussian draw at every step, ``flow`` integrates from the same
starting noise. Every policy the command evaluates or rolls out (BC's and DAgger's alike) runs this way.
The patch queries the policy one env at a time, so it is slower than the batched controller.

It tests the guess that fork's plain DAgger rounds fall because the learner samples its mode afresh at
each step near the obstacle (docs/BENCHMARKS.md, "Fork: the noise held through an episode, a scout"). It
is not an ilkit option: there it made BC worse and DAgger's rounds fell as before. Usage::

    OMP_NUM_THREADS=1 python scripts/probe_episode_noise.py bench dagger --envs fork --policy mdn ...
"""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Iterator

import numpy as np
import torch

from ilkit.execute import controller, rollout

_plain_init, _plain_act = controller.Controller.__init__, controller.Controller.act


def _init(self, *args, **kwargs) -> None:
    _plain_init(self, *args, **kwargs)
    self.episode_seeds = [0] * self.num_envs


def _reset(self, slot: int, seed: int) -> None:  # PolicyAgent.reset, which also keeps the episode's seed
    self.controller.reset([slot])
    self.controller.episode_seeds[slot] = int(seed) * 7919 + 17


class _PerEpisode:
    """Stands in for the policy inside ``Controller.act``: one query per asking env, each from its own stream."""

    def __init__(self, policy, seeds: list[int]) -> None:
        self.policy, self.config, self.seeds = policy, policy.config, seeds

    def predict_action_chunk(self, batch: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        rows = [self.policy.predict_action_chunk(batch[j:j + 1], generator=torch.Generator().manual_seed(s))
                for j, s in enumerate(self.seeds)]
        return torch.cat(rows)


def _act(self, obs: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
    live = np.ones(len(obs), dtype=bool) if active is None else np.asarray(active, dtype=bool)
    asking = [i for i in np.flatnonzero(live) if self.executors[i].needs_query()]  # as Controller.act picks them
    policy = self.policy
    self.policy = _PerEpisode(policy, [self.episode_seeds[i] for i in asking])
    try:
        return _plain_act(self, obs, active)
    finally:
        self.policy = policy


@contextmanager
def held_noise() -> Iterator[None]:
    """Within it, every ``PolicyAgent`` draws its policy's noise once per episode (the patch is undone after)."""
    saved = controller.Controller.__init__, controller.Controller.act, rollout.PolicyAgent.reset
    controller.Controller.__init__, controller.Controller.act, rollout.PolicyAgent.reset = _init, _act, _reset
    try:
        yield
    finally:
        controller.Controller.__init__, controller.Controller.act, rollout.PolicyAgent.reset = saved


def main() -> None:
    from ilkit.cli import main as ilkit_main

    sys.argv = ["ilkit", *sys.argv[1:]]
    with held_noise():
        ilkit_main()


if __name__ == "__main__":
    main()

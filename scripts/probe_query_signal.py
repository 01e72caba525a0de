"""Would a query-selective DAgger help on LunarLander? Does the learner's own uncertainty mark the
states where it disagrees with the heuristic expert?

Trains ``--members`` categorical policies (the bench's recipe: 128 x 2, 1,500 steps) on the first
``--demos`` expert demos, rolls member 0 out with the expert watching (DAgger's beta = 0 rollout, 8
episodes), and reports, for two learner-side signals, how many visited states they would query and
how many of the expert's disagreements those queries would cover:

    entropy   1 - max softmax probability of member 0 (needs no other member)
    ensemble  mutual information between the members' softmaxes (epistemic spread)
    vote      the fraction of members whose most likely choice differs from the members' vote
              (``Ensemble.disagreement`` with deterministic members)

A random choice of a fraction f of the states covers a fraction f of the disagreements on average;
a useful signal covers much more than it queries. Usage (about a minute)::

    OMP_NUM_THREADS=1 python scripts/probe_query_signal.py --demos 2
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.collect import collect
from ilkit.data import Dataset
from ilkit.envs.registry import make_env, make_expert
from ilkit.execute.mixture import MixtureAgent
from ilkit.execute.rollout import ExpertAgent, PolicyAgent, run_episodes


def probs(policy, obs: np.ndarray) -> np.ndarray:
    """(N, C) softmax of a categorical policy at raw observations (N, obs_dim)."""
    with torch.no_grad():
        logits = policy.head(policy.encode(torch.from_numpy(obs).float()[:, None]))
    return torch.softmax(logits.reshape(len(obs), -1), -1).numpy()


def entropy(p: np.ndarray) -> np.ndarray:
    return -(p * np.log(p + 1e-12)).sum(-1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=2)
    ap.add_argument("--members", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp())
    collect("lunarlander", root / "demos", args.demos, seed=args.seed)
    ds = Dataset(root / "demos")
    members = [train_on_dataset(ds, "categorical", TrainConfig(steps=1500, batch_size=256, seed=args.seed + 1000 * j, progress=False),
                                None, hidden=128, depth=2)[0] for j in range(args.members)]

    def make_agent(envs):
        expert = ExpertAgent([make_expert("lunarlander", e, "scripted") for e in envs], envs[0].action_space)
        return MixtureAgent(PolicyAgent(members[0], len(envs), seed=args.seed), expert, 0.0)

    res = run_episodes(lambda: make_env("lunarlander"), make_agent, list(range(5000, 5008)), num_envs=8)
    obs = np.concatenate([r.obs for r in res])
    disagree = (np.concatenate([r.extras["learner_action"] for r in res]) != np.concatenate([r.extras["expert_action"] for r in res])).reshape(-1)
    p = np.stack([probs(m, obs) for m in members])  # (M, N, C)
    votes = p.argmax(-1)  # (M, N) each member's most likely choice
    signals = {"entropy": 1 - p[0].max(-1), "ensemble": entropy(p.mean(0)) - entropy(p).mean(0),
               "vote": (votes != np.array([np.bincount(v, minlength=p.shape[-1]).argmax() for v in votes.T])).mean(0)}
    print(f"{args.demos} demos, {len(obs)} visited states, success {np.mean([r.success for r in res]):.3f}, "
          f"learner differs from the expert at {disagree.mean():.3f} of them")
    print("signal    threshold  queried  disagreements covered  P(disagree | queried)")
    for name, u in signals.items():
        for q in (0.01, 0.05, 0.1, 0.2, 0.3):
            m = u > q
            covered = disagree[m].sum() / max(disagree.sum(), 1)
            print(f"{name:9s} {q:9.2f}  {m.mean():7.3f}  {covered:21.3f}  {disagree[m].mean() if m.any() else 0.0:21.3f}")


if __name__ == "__main__":
    main()

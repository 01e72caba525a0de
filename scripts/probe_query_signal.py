"""Would a query-selective DAgger help? Does the learner's own uncertainty mark the states where it
disagrees with the scripted expert?

Trains ``--members`` policies (the bench's recipe: 128 x 2, 1,500 steps, training seeds s + 1000 j)
on the first ``--demos`` expert demos, rolls member 0 out with the expert watching (DAgger's beta = 0
rollout, ``--episodes`` episodes, truncated after ``--rollout-steps`` when given), and reports, for
learner-side signals, how many visited states they would query and how many of the expert's
disagreements those queries would cover. A disagreement is a different choice (discrete actions) or
``||a_learner - a_expert|| > --tau`` (continuous). Signals:

    ensemble  ``Ensemble.disagreement`` of the deterministic members: what ``--query ensemble:Q``
              thresholds (discrete: the fraction of members off the vote; continuous: the members'
              action std, mean over action dimensions)
    entropy   discrete only: 1 - max softmax probability of member 0 (needs no other member)
    mutual    discrete only: mutual information between the members' softmaxes (epistemic spread)

A random choice of a fraction f of the states covers a fraction f of the disagreements on average;
a useful signal covers much more than it queries. Usage (about a minute on LunarLander)::

    OMP_NUM_THREADS=1 python scripts/probe_query_signal.py --demos 2
    OMP_NUM_THREADS=1 python scripts/probe_query_signal.py --env metaworld/reach-v3 --policy mse \
        --demos 5 --tau 0.1 --rollout-steps 50 --episodes 16
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.algos.dagger_config import TRAIN_SEED_STRIDE
from ilkit.collect import collect
from ilkit.collect.gates import action_deviations
from ilkit.data import Dataset
from ilkit.envs.registry import make_env, make_expert
from ilkit.execute.mixture import MixtureAgent
from ilkit.execute.rollout import ExpertAgent, PolicyAgent, run_episodes
from ilkit.policies.ensemble import Ensemble


def probs(policy, obs: np.ndarray) -> np.ndarray:
    """(N, C) softmax of a categorical policy at raw observations (N, obs_dim)."""
    with torch.no_grad():
        logits = policy.head(policy.encode(torch.from_numpy(obs).float()[:, None]))
    return torch.softmax(logits.reshape(len(obs), -1), -1).numpy()


def entropy(p: np.ndarray) -> np.ndarray:
    return -(p * np.log(p + 1e-12)).sum(-1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="lunarlander")
    ap.add_argument("--policy", default="categorical")
    ap.add_argument("--demos", type=int, default=2)
    ap.add_argument("--members", type=int, default=3)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--rollout-steps", type=int, default=None)
    ap.add_argument("--tau", type=float, default=0.3, help="continuous actions: a disagreement is ||a_l - a_e|| > tau")
    ap.add_argument("--thresholds", default="0.01,0.02,0.05,0.1,0.2,0.3")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp())
    collect(args.env, root / "demos", args.demos, seed=args.seed)
    ds = Dataset(root / "demos")
    members = [train_on_dataset(ds, args.policy, TrainConfig(steps=1500, batch_size=256, seed=args.seed + TRAIN_SEED_STRIDE * j, progress=False),
                                None, hidden=128, depth=2)[0] for j in range(args.members)]
    discrete = members[0].config.discrete

    def make_agent(envs):
        expert = ExpertAgent([make_expert(args.env, e, "scripted") for e in envs], envs[0].action_space)
        return MixtureAgent(PolicyAgent(members[0], len(envs), seed=args.seed), expert, 0.0)

    def rollout_env():
        env = make_env(args.env)
        return env if args.rollout_steps is None else gym.wrappers.TimeLimit(env, args.rollout_steps)

    res = run_episodes(rollout_env, make_agent, list(range(5000, 5000 + args.episodes)), num_envs=8)
    obs = np.concatenate([r.obs for r in res])
    dev = action_deviations(np.concatenate([r.extras["learner_action"] for r in res]),
                            np.concatenate([r.extras["expert_action"] for r in res]), discrete)
    disagree = dev > (0.5 if discrete else args.tau)
    ens = Ensemble(members)
    ens.set_inference(deterministic=True)
    signals = {"ensemble": ens.disagreement(torch.from_numpy(obs).float()[:, None]).numpy()}
    if discrete:
        p = np.stack([probs(m, obs) for m in members])  # (M, N, C)
        signals |= {"entropy": 1 - p[0].max(-1), "mutual": entropy(p.mean(0)) - entropy(p).mean(0)}
    else:
        u = signals["ensemble"]
        print(f"ensemble std: median {np.median(u):.4f}, 90th percentile {np.quantile(u, 0.9):.4f}; "
              f"correlation with ||a_l - a_e|| {np.corrcoef(u, dev)[0, 1]:.3f}")
    print(f"{args.env}, {args.demos} demos, {len(obs)} visited states, success {np.mean([r.success for r in res]):.3f}, "
          f"learner differs from the expert at {disagree.mean():.3f} of them")
    print("signal    threshold  queried  disagreements covered  P(disagree | queried)")
    for name, u in signals.items():
        for q in (float(x) for x in args.thresholds.split(",")):
            m = u > q
            covered = disagree[m].sum() / max(disagree.sum(), 1)
            print(f"{name:9s} {q:9.4g}  {m.mean():7.3f}  {covered:21.3f}  {disagree[m].mean() if m.any() else 0.0:21.3f}")


if __name__ == "__main__":
    main()

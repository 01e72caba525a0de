"""How new are a policy's own states to it? The novelty gate's distance along learner-only rollouts.

Rolls a saved policy (a DAgger round's ``round_NNN``) out alone on seeds ``--seed`` .. ``--seed +
--episodes - 1`` for at most ``--max-steps`` steps, and measures at every visited state the distance the
novelty gate (``--gate-novelty R``) and novelty queries (``--query novelty:R``) compare with R: to the
nearest state the policy was trained on, in its normalized observation. The training states are the first
``--demo-episodes`` episodes of ``--demos`` (the run's starting demos) and every step of ``--data`` (its
corrections). Per episode it prints won or lost, the length, the median, 90th percentile and largest
distance, the first step whose distance exceeds each R of ``--radii``, and, for each named slice of
``--slices`` (``goal:36:39,puck:4:7``: observation dimensions, as the policy reads them), the part of the
first state's distance that lies in those dimensions. Inference only (seconds a rollout). Usage::

    OMP_NUM_THREADS=1 python scripts/probe_novelty.py RUN/round_005 --env metaworld/push-v3 [--env-kwargs obs=relative] \
        --demos WORKDIR/metaworld_push-v3/demos --demo-episodes 2 \
        --data RUN/corrections --seed 5000 --episodes 10 --max-steps 150 --slices goal:36:39,puck:4:7
"""

from __future__ import annotations

import argparse

import numpy as np

from ilkit.algos.queries import NoveltyCover, nearest_known
from ilkit.data.dataset import Dataset
from ilkit.envs.registry import make_env, parse_env_kwargs
from ilkit.execute.rollout import run_episodes
from ilkit.policies.checkpoint import load_policy


def rollout(policy, env_id: str, seed: int, max_steps: int, env_kwargs: dict | None = None) -> tuple[bool, np.ndarray]:
    """(won, the raw observations visited, one per step) of ``policy`` alone on ``seed``."""
    [episode] = run_episodes(lambda: make_env(env_id, **(env_kwargs or {})), lambda envs: policy, [seed], num_envs=1,
                             agent_seeds=[seed], max_steps=max_steps)
    return episode.success, episode.obs


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--env", default="metaworld/push-v3")
    ap.add_argument("--demos", required=True, help="the run's demo dataset")
    ap.add_argument("--demo-episodes", type=int, required=True, help="how many of its first episodes it trained on")
    ap.add_argument("--data", action="append", default=[], help="a further dataset it trained on (repeatable)")
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--max-steps", type=int, default=150)
    ap.add_argument("--env-kwargs", action="append", default=[], help="key=value env option the run used (repeatable), "
                    "e.g. obs=relative for --metaworld-obs relative")
    ap.add_argument("--radii", default="2,2.5,3,5")
    ap.add_argument("--slices", default="", help="NAME:START:STOP,... dimensions to split the first state's distance by")
    args = ap.parse_args()
    slices = {}
    for part in filter(None, args.slices.split(",")):
        name, *bounds = part.split(":")
        if len(bounds) != 2 or not all(b.isdigit() for b in bounds):
            ap.error(f"--slices {part!r}: use NAME:START:STOP with whole numbers, e.g. goal:36:39")
        slices[name] = slice(int(bounds[0]), int(bounds[1]))
    policy = load_policy(args.run)
    known = [Dataset(args.demos).load_steps(list(range(args.demo_episodes))).obs]
    known += [Dataset(d).load_steps().obs for d in args.data]
    cover = NoveltyCover(policy, np.concatenate(known), radius=0.0)
    radii = [float(r) for r in args.radii.split(",")]
    env_kwargs = parse_env_kwargs(args.env_kwargs)
    print(f"{len(cover.known)} training states")
    for seed in range(args.seed, args.seed + args.episodes):
        won, visited = rollout(policy, args.env, seed, args.max_steps, env_kwargs)
        z = cover.read(visited)
        nearest, which = nearest_known(z, cover.known)
        d = np.sqrt(nearest)
        gap0 = z[0] - cover.known[which[0]]
        parts = "".join(f"; first state's {k} {np.linalg.norm(gap0[v]):.2f}" for k, v in slices.items())
        firsts = ", ".join(f"> {r:g}: {int(np.argmax(d > r)) if (d > r).any() else 'never'}" for r in radii)
        print(f"seed {seed} {'won ' if won else 'lost'} {len(d):3d} steps: distance median {np.median(d):.2f}, "
              f"p90 {np.percentile(d, 90):.2f}, max {d.max():.2f}; first step {firsts}; first state {d[0]:.2f}{parts}")


if __name__ == "__main__":
    main()

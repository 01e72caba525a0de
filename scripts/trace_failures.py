"""Where does a trained policy part from the scripted expert, and would the auto gate see it?

Rolls a saved policy (a run directory, e.g. a DAgger round's ``round_NNN``) out alone, with the
expert watching but never acting, on seeds ``--seed`` .. ``--seed + --episodes - 1`` for at most
``--max-steps`` steps. Per lost episode it prints the length, the first step whose gap
``||a_learner - a_expert||`` exceeds 1, the fraction of steps above 1 and above ``--tau``, and, on
Meta-World, the object's distance to the target (start, closest, final). Then, for each gate window
W of ``--windows``, the fraction of won and of lost episodes in which ``AutoGate(tau, window=W)``
would take over at least once (the mean gap of the last W steps above tau), and the take-over
onsets per episode. Continuous actions only. Usage (about a minute)::

    OMP_NUM_THREADS=1 python scripts/trace_failures.py RUN/round_028 --env metaworld/push-v3 \
        --seed 1000 --episodes 40 --max-steps 500
"""

from __future__ import annotations

import argparse

import numpy as np

from ilkit.envs.registry import make_env, make_expert
from ilkit.execute.rollout import PolicyAgent, from_env_action, to_env_action
from ilkit.policies.checkpoint import load_policy


def trace(policy, env_id: str, seed: int, max_steps: int) -> tuple[bool, np.ndarray, list[float]]:
    """(won, per-step gaps, per-step object-to-target distances: empty where the env reports none)."""
    env = make_env(env_id)
    expert = make_expert(env_id, env)
    obs, _ = env.reset(seed=seed)
    expert.reset(seed=seed)
    agent = PolicyAgent(policy, 1, seed=seed)
    agent.reset(0, seed)
    gaps, dists, won = [], [], False
    for _ in range(max_steps):
        action = agent.act(np.asarray(obs, dtype=np.float32)[None], np.array([True]))[0]
        label = from_env_action(expert.act(obs), env.action_space)
        obs, _, terminated, truncated, info = env.step(to_env_action(action, env.action_space))
        gaps.append(float(np.linalg.norm(action - label)))
        if "obj_to_target" in info:
            dists.append(float(info["obj_to_target"]))
        if info.get("success"):
            won = True
            break
        if terminated or truncated:
            break
    env.close()
    return won, np.array(gaps), dists


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--env", default="metaworld/push-v3")
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--max-steps", type=int, default=500)
    ap.add_argument("--tau", type=float, default=0.3)
    ap.add_argument("--windows", default="1,3,5,10")
    args = ap.parse_args()
    policy = load_policy(args.run)
    windows = [int(w) for w in args.windows.split(",")]
    onsets: dict[tuple[int, bool], list[int]] = {}
    for seed in range(args.seed, args.seed + args.episodes):
        won, gaps, dists = trace(policy, args.env, seed, args.max_steps)
        if not won:
            first = int(np.argmax(gaps > 1.0)) if (gaps > 1.0).any() else None
            where = f" object to target {dists[0]:.3f} / {min(dists):.3f} / {dists[-1]:.3f}" if dists else ""
            print(f"lost seed {seed}: {len(gaps)} steps, gap > 1 first at {first}, at {np.mean(gaps > 1):.2f} "
                  f"of steps, > {args.tau} at {np.mean(gaps > args.tau):.2f};{where}")
        for w in windows:
            over = np.convolve(gaps, np.ones(w) / w)[: len(gaps)] > args.tau  # steps before the first count as 0
            onsets.setdefault((w, won), []).append(int(np.sum(np.diff(np.r_[0, over.astype(int)]) == 1)))
    for (w, won), counts in sorted(onsets.items()):
        c = np.array(counts)
        print(f"window {w:2d}, {'won ' if won else 'lost'} episodes {len(c):2d}: gate takes over in {np.mean(c > 0):.2f}, "
              f"{c.mean():.1f} onsets an episode")


if __name__ == "__main__":
    main()

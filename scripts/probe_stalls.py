"""Where do a plain-DAgger run's labels go? Stalls and crawls in the learner's rollouts.

Plain DAgger labels every state its rollouts visit. When the learner stalls (its action near zero,
the state barely changing), a capped rollout spends the rest of its steps, and labels, on nearly
one state. For each rollout of RUNDIR/rollouts this reports its length, its "slow" steps (the
observation, normalized by round 0's policy, changes in max-norm by less than the expert's own
``--percentile``-th per-step change in the expert demos ``--demos``), how many states a thinning
rule would keep (a state is kept when it differs from the last kept one by more than that change;
the same rule keeps most of the expert's states), and how far the round's learner (the policy
that drove it) and the next round's policy (trained on its labels) are from its expert labels.
Inference only (seconds). Usage::

    OMP_NUM_THREADS=1 python scripts/probe_stalls.py RUNDIR --demos DEMOS_DIR
"""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import numpy as np
import torch

from ilkit.data import Dataset
from ilkit.data.schema import OBS
from ilkit.errors import IlkitError
from ilkit.policies.checkpoint import load_policy
from ilkit.policies.policy import Policy


def step_changes(obs: np.ndarray) -> np.ndarray:
    """(T - 1,) max-norm change of the (normalized) observation from one step to the next."""
    return np.abs(np.diff(obs, axis=0)).max(axis=1)


def thinned(obs: np.ndarray, d: float) -> int:
    """How many states a rollout keeps when a state counts only if it differs from the last kept one by more than ``d``."""
    kept, last = 1, obs[0]
    for o in obs[1:]:
        if np.abs(o - last).max() > d:
            kept, last = kept + 1, o
    return kept


@functools.cache
def round_policy(run: Path, k: int) -> Policy | None:
    """Round ``k``'s policy of ``run``, loaded once (None: no such round)."""
    path = run / f"round_{k:03d}"
    return load_policy(path) if (path / "model.safetensors").is_file() else None


def fit_error(run: Path, k: int, obs: np.ndarray, expert: np.ndarray) -> float | None:
    """Mean max-dim |a_policy - a_expert| of round ``k``'s policy on these states (None: no such round)."""
    policy = round_policy(run, k)
    if policy is None:
        return None
    with torch.no_grad():
        pred = policy.predict_action_chunk(torch.tensor(obs, dtype=torch.float32)[:, None])[:, 0].numpy()
    return float(np.abs(pred - expert).max(axis=1).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a plain-DAgger run directory (ilkit dagger --out, or a bench --workdir run)")
    ap.add_argument("--demos", type=Path, required=True, help="expert demos of the same env (e.g. a bench seed's demos/)")
    ap.add_argument("--percentile", type=float, default=5.0)
    args = ap.parse_args()
    base = round_policy(args.run, 0)
    if base is None:
        raise SystemExit(f"{args.run}: no round_000 policy (not a DAgger run directory)")
    if base.config.discrete or base.config.n_obs != 1:
        raise SystemExit(f"{args.run}: this probe reads continuous actions and single observations")

    def norm(obs: np.ndarray) -> np.ndarray:
        return base.normalizer.normalize(OBS, torch.tensor(obs, dtype=torch.float32)).numpy()

    demos = Dataset(args.demos)
    expert_obs = [norm(demos.load_episode(i).obs) for i in range(len(demos))]
    d = float(np.percentile(np.concatenate([step_changes(o) for o in expert_obs]), args.percentile))
    kept = sum(thinned(o, d) for o in expert_obs)
    print(f"expert demos {args.demos}: {len(demos)} episodes; the {args.percentile:g}th percentile of their per-step "
          f"change is {d:.3f}; thinning at it keeps {kept} of {demos.num_steps} expert states")
    roll = Dataset(args.run / "rollouts")
    print("round  seed    steps  success  slow_steps  kept_by_thinning  driver_error  next_round_error")
    total = slow_total = kept_total = 0
    for i, meta in enumerate(roll.episodes):
        ep = roll.load_episode(i)
        obs = norm(ep.obs)
        slow = int((step_changes(obs) < d).sum())
        k = thinned(obs, d)
        r = meta.tags["round"]
        drv, nxt = fit_error(args.run, r - 1, ep.obs, ep.extra["action.expert"]), fit_error(args.run, r, ep.obs, ep.extra["action.expert"])
        print(f"{r:5d}  {meta.tags['rollout_seed']:6d}  {meta.length:5d}  {str(meta.success):7s}  {slow:10d}  {k:16d}  "
              f"{drv if drv is None else round(drv, 3)!s:12s}  {nxt if nxt is None else round(nxt, 3)!s}")
        total, slow_total, kept_total = total + meta.length, slow_total + slow, kept_total + k
    print(f"all rollouts: {total} steps (labels), {slow_total} slow, {kept_total} kept by thinning")


if __name__ == "__main__":
    try:
        main()
    except IlkitError as e:
        raise SystemExit(f"error: {e}") from None

"""How costly are a LunarLander learner's differing choices, by the heuristic's own scores?

Reads a kept run's rollouts (RUNDIR/rollouts: every visited state with the learner's proposal and the
expert's label) and scores each proposal with ``expert.action_scores``: its regret is the score of the
expert's choice minus that of the learner's (0 where they agree). Per round it prints the visited
states, the fraction where the choices differ, the fractions where the regret exceeds each of
``--taus``, and the steps the expert drove. An action gate (``--gate-deviation action``) takes over at
every differing choice; a regret gate at tau only where the regret exceeds tau. Inference only
(seconds). Usage::

    python scripts/probe_regret.py RUNDIR [--taus 0.02,0.05,0.1]
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from ilkit.algos.dagger import DaggerRun
from ilkit.data import Dataset
from ilkit.envs.registry import make_env, make_expert
from ilkit.errors import IlkitError


def regrets(expert, obs: np.ndarray, learner: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(T,) the expert's score of its own choice minus that of the learner's, at each visited state."""
    out = np.empty(len(obs))
    for t, (o, a, e) in enumerate(zip(obs, learner.reshape(len(obs), -1)[:, 0], labels.reshape(len(obs), -1)[:, 0])):
        scores = expert.action_scores(o)
        out[t] = scores[int(e)] - scores[int(a)]
    return out


def rounds_table(run: Path, taus: list[float]) -> list[dict]:
    """One row per round of ``run``'s rollouts: states, differ, regret_above {tau: fraction}, expert_steps."""
    cfg = DaggerRun.resume(run).cfg
    env = make_env(cfg.env, **cfg.env_kwargs)
    expert = make_expert(cfg.env, env, cfg.expert)
    if not callable(getattr(expert, "action_scores", None)):
        raise IlkitError(f"{run}: the {cfg.env} expert has no action_scores (this probe scores discrete choices)")
    per_round: dict[int, list[tuple[np.ndarray, np.ndarray, int]]] = defaultdict(list)
    roll = Dataset(run / "rollouts")
    for i, meta in enumerate(roll.episodes):
        ep = roll.load_episode(i)
        learner, labels = ep.extra["action.learner"], ep.extra["action.expert"]
        differ = learner.reshape(len(learner), -1)[:, 0] != labels.reshape(len(labels), -1)[:, 0]
        per_round[int(meta.tags["round"])].append((regrets(expert, ep.obs, learner, labels), differ, int(ep.extra["expert_acted"].sum())))
    rows = []
    for r in sorted(per_round):
        reg = np.concatenate([x[0] for x in per_round[r]])
        rows.append({"round": r, "states": len(reg), "differ": float(np.concatenate([x[1] for x in per_round[r]]).mean()),
                     "regret_above": {t: float((reg > t).mean()) for t in taus}, "expert_steps": sum(x[2] for x in per_round[r])})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a lunarlander DAgger / HG-DAgger run directory (ilkit dagger --out, or a bench --workdir run)")
    ap.add_argument("--taus", default="0.02,0.05,0.1", help="comma-separated regret thresholds")
    args = ap.parse_args()
    try:
        taus = [float(t) for t in args.taus.split(",")]
    except ValueError:
        raise IlkitError(f"--taus {args.taus!r}: give comma-separated numbers") from None
    rows = rounds_table(args.run, taus)
    print("round  states  differ  " + "  ".join(f"regret>{t:g}" for t in taus) + "  expert_steps")
    for row in rows:
        print(f"{row['round']:5d}  {row['states']:6d}  {row['differ']:6.3f}  "
              + "  ".join(f"{row['regret_above'][t]:{len(f'regret>{t:g}')}.3f}" for t in taus) + f"  {row['expert_steps']:12d}")


if __name__ == "__main__":
    try:
        main()
    except IlkitError as e:
        raise SystemExit(f"error: {e}") from None

"""Scout: a point's three training-seed policies deployed as one mean ensemble, against their mean success.

``ilkit bench dagger --train-seeds 3`` reports each point's success as the mean of three policies trained
on the same data. This probe asks what deploying the three together (``Ensemble``, combine ``mean``: the
average of their actions) would score instead, on BC's points and on a kept DAgger run's rounds alike,
with every policy evaluated on the same episodes. Two modes::

    python scripts/probe_ensemble_eval.py run RUNDIR [--rounds 2,4,8] [--episodes 120] [--seed 1000]
    python scripts/probe_ensemble_eval.py bc ENV --demos 10,20 --data-seed S [--steps 1500 --hidden 128 --depth 2]
        [--train-seeds 3] [--work DIR] [--episodes 120] [--seed 1000]

``run`` reads RUNDIR/round_NNN (member 0) and its train_seed_J folders; ``bc`` trains as the bench does
(``bench.dagger.bc_policies``: the first N demos of seeds S, S + 1, ... collected into ``--work``, policy j
from seed S + 1000 j) and keeps nothing but the demos. Each line (JSON): the point, its labels, each member's success, their mean,
the ensemble's success, and the episodes lost: by any member, by all of them, by the ensemble (counts),
with each one's lost seeds.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ilkit.bench.dagger import BenchConfig, bc_policies, ensure_demos
from ilkit.data import Dataset
from ilkit.eval.evaluate import evaluate_policy
from ilkit.policies.checkpoint import load_policy
from ilkit.policies.ensemble import Ensemble


def score(members: list, env: str, episodes: int, seed: int, env_kwargs: dict) -> dict:
    """Each member's success rate and lost seeds, and the mean ensemble's, all on episodes seed..seed+episodes-1."""
    reports = [evaluate_policy(m, env, episodes, seed=seed, env_kwargs=env_kwargs)[0] for m in members]
    together = evaluate_policy(Ensemble(members, combine="mean"), env, episodes, seed=seed, env_kwargs=env_kwargs)[0]
    lost = [set(r.failed_seeds) for r in reports]
    return {"members": [r.success_rate for r in reports], "members_mean": round(sum(r.success_rate for r in reports) / len(reports), 4),
            "ensemble": together.success_rate, "lost_by_any": len(set.union(*lost)), "lost_by_all": len(set.intersection(*lost)),
            "lost_by_ensemble": len(together.failed_seeds), "members_lost": [r.failed_seeds for r in reports],
            "ensemble_lost": together.failed_seeds}


def line(point: str, labels: int, scores: dict) -> str:
    return json.dumps({"point": point, "expert_labels": labels, **scores})


def run_mode(args: argparse.Namespace) -> None:
    root = Path(args.rundir)
    cfg = json.loads((root / "dagger.json").read_text())
    rounds = {int(r["round"]): r for r in map(json.loads, (root / "rounds.jsonl").read_text().splitlines())}
    for k in [int(x) for x in args.rounds.split(",")] if args.rounds else sorted(rounds):
        base = root / f"round_{k:03d}"
        members = [load_policy(base)] + [load_policy(base / f"train_seed_{j}") for j in range(1, cfg["train_seeds"])]
        print(line(f"round {k}", rounds[k]["expert_labels"], score(members, cfg["env"], args.episodes, args.seed, cfg["env_kwargs"])),
              flush=True)


def bc_mode(args: argparse.Namespace) -> None:
    demos = [int(x) for x in args.demos.split(",")]
    cfg = BenchConfig(policy="mse", bc_demos=demos, steps=args.steps, hidden=args.hidden, depth=args.depth,
                      train_seeds=args.train_seeds, seed=args.data_seed)
    work = Path(args.work)
    ensure_demos(args.env, work / "demos", max(demos), args.data_seed, {})
    ds = Dataset(work / "demos")
    for n in demos:
        members = list(bc_policies(args.env, cfg, ds, n))
        print(line(f"bc {n} demos", sum(m.length for m in ds.episodes[:n]), score(members, args.env, args.episodes, args.seed, {})),
              flush=True)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="mode", required=True)
    r = sub.add_parser("run")
    r.add_argument("rundir")
    r.add_argument("--rounds", default=None)
    b = sub.add_parser("bc")
    b.add_argument("env")
    b.add_argument("--demos", required=True)
    b.add_argument("--data-seed", type=int, required=True)
    b.add_argument("--train-seeds", type=int, default=3)
    b.add_argument("--steps", type=int, default=1500)
    b.add_argument("--hidden", type=int, default=128)
    b.add_argument("--depth", type=int, default=2)
    b.add_argument("--work", default="runs/probe_ensemble")
    for q in (r, b):
        q.add_argument("--episodes", type=int, default=120)
        q.add_argument("--seed", type=int, default=1000)
    args = p.parse_args()
    run_mode(args) if args.mode == "run" else bc_mode(args)


if __name__ == "__main__":
    main()

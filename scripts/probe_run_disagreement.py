"""Would ``--query ensemble:Q`` have asked at the right states of a DAgger / HG-DAgger run?

For each round k given, loads round k's training-seed policies (``--train-seeds`` >= 2 runs keep
them in round_k/ and round_k/train_seed_J/) as one deterministic ensemble, scores the states of
round k+1's learner rollouts (RUNDIR/rollouts), and reports, for each threshold Q, the fraction of
states whose ``Ensemble.disagreement`` exceeds Q (what a query at Q would ask) and the fraction of
the learner's mistakes among them (``||a_learner - a_expert|| > --tau``, or a different choice for
discrete actions). A random choice of a fraction f of the states covers f of the mistakes on
average. Inference only (seconds). Usage::

    OMP_NUM_THREADS=1 python scripts/probe_run_disagreement.py RUNDIR --rounds 0,4,10
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from ilkit.collect.gates import action_deviations
from ilkit.data import Dataset
from ilkit.policies.checkpoint import load_policy
from ilkit.policies.ensemble import Ensemble


def score(run: Path, k: int, tau: float, thresholds: list[float]) -> dict:
    """{states, wrong (fraction of mistakes), asks: {Q: fraction asked}, covers: {Q: fraction of mistakes asked}}."""
    base = run / f"round_{k:03d}"
    members = [load_policy(base)] + [load_policy(d) for d in sorted(base.glob("train_seed_*"))]
    if len(members) < 2:
        raise SystemExit(f"{base}: one policy only (the run needs --train-seeds >= 2)")
    ens = Ensemble(members)
    ens.set_inference(deterministic=True)
    if ens.config.n_obs != 1:
        raise SystemExit(f"{base}: policies read {ens.config.n_obs} observations; this probe scores single states")
    roll = Dataset(run / "rollouts")
    eps = [roll.load_episode(i) for i, m in enumerate(roll.episodes) if m.tags.get("round") == k + 1]
    if not eps:
        raise SystemExit(f"{run}: no rollouts of round {k + 1}")
    obs = np.concatenate([e.obs for e in eps])
    la = np.concatenate([e.extra["action.learner"] for e in eps])
    ea = np.concatenate([e.extra["action.expert"] for e in eps])
    with torch.no_grad():
        dis = ens.disagreement(torch.from_numpy(obs).float()).numpy()
    wrong = action_deviations(la, ea, members[0].config.discrete) > tau
    asks = {q: float((dis > q).mean()) for q in thresholds}
    covers = {q: float(((dis > q) & wrong).sum() / max(int(wrong.sum()), 1)) for q in thresholds}
    return {"states": len(obs), "wrong": float(wrong.mean()), "asks": asks, "covers": covers}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a DAgger run directory (ilkit dagger --out, or a bench --workdir run)")
    ap.add_argument("--rounds", default="0", help="comma-separated rounds k: round k's policies on round k+1's states")
    ap.add_argument("--tau", type=float, default=0.3)
    ap.add_argument("--thresholds", default="0.01,0.02,0.03,0.05,0.08,0.1,0.15")
    args = ap.parse_args()
    qs = [float(q) for q in args.thresholds.split(",")]
    for k in (int(r) for r in args.rounds.split(",")):
        s = score(args.run, k, args.tau, qs)
        print(f"round {k} -> {k + 1}: {s['states']} states, learner wrong at {s['wrong']:.2f}")
        for q in qs:
            print(f"  Q={q}: asks {s['asks'][q]:.2f}, covers {s['covers'][q]:.2f} of mistakes")


if __name__ == "__main__":
    main()

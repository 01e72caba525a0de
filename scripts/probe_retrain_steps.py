"""Is a DAgger / HG-DAgger run's plateau its training budget? Retrain its rounds' data with more steps.

For each round k given, rebuilds the data round k trained on (the demos and the corrections of
rounds <= k, through ``DaggerRun.training_steps``), trains the run's ``train_seeds`` policies on it
from scratch with ``--steps`` steps (the run's own seeds, sampler and network), and evaluates them as
the run does (``DaggerRun.evaluate``: its eval seeds and episodes). With ``--steps`` equal to the
run's, this reproduces the run's own row (for a run that retrains from scratch, the default). The
run directory is only read; the policies go to OUT/round_K_steps_S, and one JSON line per point is
printed. Usage::

    OMP_NUM_THREADS=1 python scripts/probe_retrain_steps.py RUNDIR --rounds 16,23,32 --steps 4500 --out DIR
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from ilkit.algos.corrections import buffers
from ilkit.algos.dagger import DaggerRun


def retrain(run_dir: Path, k: int, steps: int, out: Path) -> dict[str, Any]:
    """Round ``k``'s data of ``run_dir``, trained ``steps`` steps per policy; its mean and per-policy success."""
    run = DaggerRun.resume(run_dir)
    done = len(run.finished_rounds())
    if not 0 <= k < done:
        raise SystemExit(f"{run_dir}: round {k} is not a finished round (it has rounds 0..{done - 1})")
    corr, roll = buffers(run.root, run.info)
    data = run.training_steps(run.demos(), corr, roll, k)
    run.root = out / f"round_{k:03d}_steps_{steps}"  # fit writes its checkpoints under run.root
    run.cfg.steps = steps
    evs = [run.evaluate(run.fit(data, None, k, member=j)) for j in range(run.cfg.train_seeds)]
    rates = [e["success_rate"] for e in evs]
    return {"round": k, "steps": steps, "expert_labels": int(len(data.action)), "success_rate": float(np.mean(rates)),
            "success_rates": rates, "mean_return": float(np.mean([e["mean_return"] for e in evs]))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a DAgger run directory (ilkit dagger --out, or a bench --workdir run)")
    ap.add_argument("--rounds", default="0", help="comma-separated finished rounds")
    ap.add_argument("--steps", type=int, required=True, help="training steps of each policy")
    ap.add_argument("--out", type=Path, required=True, help="where the retrained policies go")
    args = ap.parse_args()
    if args.run.resolve() == args.out.resolve():
        raise SystemExit("--out must not be the run directory (its checkpoints would be replaced)")
    for k in (int(r) for r in args.rounds.split(",")):
        print(json.dumps(retrain(args.run, k, args.steps, args.out)), flush=True)


if __name__ == "__main__":
    main()

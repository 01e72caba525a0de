"""Does a DAgger / HG-DAgger run repeat itself here? Redo one of its rounds and compare with what it kept.

For round k >= 1 of RUNDIR: redoes the round's rollouts from the kept round k-1 policy (the run's
own seeds, gate and rollout cap) and compares their observations with the kept rollouts; then
retrains the round's policy (member 0, the one that drives the next round) from the kept data and
compares its weights with the kept ``round_K/model.safetensors``, byte for byte. ``--threads`` sets
torch's thread count first (the run's rows can repeat only at the thread count it ran at);
``--warm J`` first does round J's rollouts and a training on its data in the same process, to see
whether a process's history changes anything. The run directory is only read; the retrained policy
goes to OUT. Usage::

    OMP_NUM_THREADS=1 python scripts/probe_determinism.py RUNDIR --round 5 --out DIR [--threads 2] [--warm 3]
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ilkit.algos.corrections import buffers
from ilkit.algos.dagger import DaggerRun
from ilkit.execute.rollout import run_episodes
from ilkit.policies.checkpoint import load_policy


def rollouts(run: DaggerRun, k: int) -> list[Any]:
    """Round ``k``'s rollouts redone from the kept round k-1 policy (nothing is written)."""
    beta, seeds = run.rollout_plan(k)
    prev = load_policy(run.root / f"round_{k - 1:03d}")
    return run_episodes(run._rollout_env, run._agents(prev, beta), seeds, num_envs=run.cfg.num_envs)


def probe(run_dir: Path, k: int, out: Path, warm: int | None = None) -> dict[str, Any]:
    """Redoes round ``k`` of ``run_dir`` (after round ``warm``'s work, if given); what matched what it kept."""
    run = DaggerRun.resume(run_dir)
    done = len(run.finished_rounds())
    for r in (k, warm):
        if r is not None and not 1 <= r < done:
            raise SystemExit(f"{run_dir}: round {r} is not a finished round after round 0 (it has rounds 0..{done - 1})")
    if run.cfg.retrain != "scratch" or run.cfg.query != "all" or run.cfg.init_run is not None:
        raise SystemExit(f"{run_dir}: the probe redoes runs that retrain from scratch and label every visited state")
    corr, roll = buffers(run.root, run.info)
    demos = run.demos()
    if warm is not None:
        rollouts(run, warm)
        data = run.training_steps(demos, corr, roll, warm)
        kept_root, run.root = run.root, out / "warm"
        run.fit(data, None, warm, member=1)
        run.root = kept_root
    kept = {m.tags["rollout_seed"]: i for i, m in enumerate(roll.episodes) if m.tags.get("round") == k}
    same_obs = []
    for res in rollouts(run, k):
        obs = roll.load_episode(kept[res.seed]).obs
        same_obs.append(obs.shape == np.shape(res.obs) and bool(np.array_equal(obs, np.asarray(res.obs, dtype=obs.dtype))))
    data = run.training_steps(demos, corr, roll, k)
    kept_weights = (run.root / f"round_{k:03d}" / "model.safetensors").read_bytes()
    run.root = out / f"round_{k:03d}_redo"  # fit writes its checkpoints under run.root
    run.fit(data, None, k)
    new_weights = (run.root / f"round_{k:03d}" / "model.safetensors").read_bytes()
    return {"round": k, "warm": warm, "torch_threads": torch.get_num_threads(), "rollouts_same": same_obs,
            "weights_same": kept_weights == new_weights, "kept_md5": hashlib.md5(kept_weights).hexdigest()[:12],
            "redo_md5": hashlib.md5(new_weights).hexdigest()[:12]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--round", type=int, required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--warm", type=int, default=None)
    a = ap.parse_args()
    if a.out.resolve() == a.run.resolve():
        raise SystemExit(f"--out {a.out}: must not be the run directory (the run is only read)")
    if a.threads is not None:
        torch.set_num_threads(a.threads)
    print(json.dumps(probe(a.run, a.round, a.out, a.warm)))


if __name__ == "__main__":
    main()

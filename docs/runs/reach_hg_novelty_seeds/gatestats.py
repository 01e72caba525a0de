"""Take-overs and labels per round over the nine seeds' rounds 0-16 (SAMPLER_seedS_rounds.jsonl: each
seed workdir's rounds.jsonl, copied here). Usage, from the repo root:
.venv/bin/python docs/runs/reach_hg_novelty_seeds/gatestats.py [uniform|balanced]"""
import glob
import json
import sys

import numpy as np

files = sorted(glob.glob(f"docs/runs/reach_hg_novelty_seeds/{sys.argv[1] if len(sys.argv) > 1 else 'uniform'}_seed*_rounds.jsonl"))
rows = [[json.loads(line) for line in open(f)][:17] for f in files]
takeovers = np.array([[r["interventions"] for r in rr[1:]] for rr in rows])
labels = np.diff(np.array([[r["correction_labels"] for r in rr] for rr in rows]), axis=1)
steps = np.array([[r["rollout_steps"] for r in rr[1:]] for rr in rows])
print("seeds", len(rows))
print("take-overs a round, rounds 1-16 (mean over seeds):", np.round(takeovers.mean(0), 1).tolist())
print("labels a round, rounds 1-16 (mean over seeds):", np.round(labels.mean(0), 1).tolist())
print(f"take-overs {takeovers.sum()}, labels {labels.sum()}, labels per take-over {labels.sum() / takeovers.sum():.1f}, "
      f"asked at {labels.sum() / steps.sum():.3f} of the rollouts' steps")
print(f"rounds 5-16: seed-rounds that ask nothing {int((labels[:, 4:] == 0).sum())} of {labels[:, 4:].size}")

"""Take-overs and labels per round over the nine seeds' rounds 0-16 (SAMPLER_seedS_rounds.jsonl: each
seed workdir's rounds.jsonl, copied here), and over rounds 17-24 where the files hold them (balanced's,
copied after its 24-round extension). Usage, from the repo root:
.venv/bin/python docs/runs/reach_hg_novelty_seeds/gatestats.py [uniform|balanced]"""
import glob
import json
import sys

import numpy as np

files = sorted(glob.glob(f"docs/runs/reach_hg_novelty_seeds/{sys.argv[1] if len(sys.argv) > 1 else 'uniform'}_seed*_rounds.jsonl"))
full = [[json.loads(line) for line in open(f)] for f in files]
rows = [rr[:17] for rr in full]
takeovers = np.array([[r["interventions"] for r in rr[1:]] for rr in rows])
labels = np.diff(np.array([[r["correction_labels"] for r in rr] for rr in rows]), axis=1)
steps = np.array([[r["rollout_steps"] for r in rr[1:]] for rr in rows])
print("seeds", len(rows))
print("take-overs a round, rounds 1-16 (mean over seeds):", np.round(takeovers.mean(0), 1).tolist())
print("labels a round, rounds 1-16 (mean over seeds):", np.round(labels.mean(0), 1).tolist())
print(f"take-overs {takeovers.sum()}, labels {labels.sum()}, labels per take-over {labels.sum() / takeovers.sum():.1f}, "
      f"asked at {labels.sum() / steps.sum():.3f} of the rollouts' steps")
print(f"rounds 5-16: seed-rounds that ask nothing {int((labels[:, 4:] == 0).sum())} of {labels[:, 4:].size}")
late = [rr[16:] for rr in full if len(rr) > 17]
if late:
    takeovers = np.array([[r["interventions"] for r in rr[1:]] for rr in late])
    labels = np.diff(np.array([[r["correction_labels"] for r in rr] for rr in late]), axis=1)
    steps = np.array([[r["rollout_steps"] for r in rr[1:]] for rr in late])
    print(f"rounds 17-{16 + labels.shape[1]}, {len(late)} seeds: labels a round (mean over seeds)",
          np.round(labels.mean(0), 1).tolist())
    print(f"take-overs {takeovers.sum()}, labels {labels.sum()}, labels per take-over {labels.sum() / takeovers.sum():.1f}, "
          f"asked at {labels.sum() / steps.sum():.3f} of the rollouts' steps, "
          f"seed-rounds that ask nothing {int((labels == 0).sum())} of {labels.size}")

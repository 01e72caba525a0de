"""Where does BC need many demos? BC's curve alone (success vs demos), with ``ilkit bench dagger``'s recipe.

Collects ``max(--demos)`` expert demos of each task from seed ``--seed`` (seeds s, s + 1, ...) and trains
BC on the first n of them for each n, exactly as ``ilkit bench dagger`` trains its BC rows (MSE head
unless ``--policy``, MLP 128 x 2, 1,500 steps, one training seed), then evaluates on seeds 1000.. beside
the expert. One JSON line per point. A task where BC reaches the expert from 2-5 demos leaves DAgger
nothing to halve; this picks the task before any DAgger run. Usage (about 2 minutes a task)::

    OMP_NUM_THREADS=1 python scripts/scout_bc_curve.py --tasks metaworld/push-v3,metaworld/door-open-v3
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from ilkit.bench.dagger import BenchConfig, bc_row, expert_and_demos


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default="metaworld/push-v3")
    ap.add_argument("--demos", default="2,5,10,20,40")
    ap.add_argument("--policy", default="mse")
    ap.add_argument("--episodes", type=int, default=20, help="evaluation episodes per point (seeds 1000..)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    demos = [int(n) for n in args.demos.split(",")]
    cfg = BenchConfig(policy=args.policy, bc_demos=demos, eval_episodes=args.episodes, seed=args.seed)
    start = time.time()
    for env in args.tasks.split(","):
        root = Path(tempfile.mkdtemp())
        common = expert_and_demos(env, cfg, root)
        for n in demos:
            row = bc_row(env, cfg, root, n, common)
            keep = ("env", "demos", "expert_labels", "success_rate", "mean_return", "expert_success_rate")
            print(json.dumps({**{k: row[k] for k in keep}, "seconds": round(time.time() - start)}), flush=True)


if __name__ == "__main__":
    main()

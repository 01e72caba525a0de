"""Quickstart of the Python API: Fork demos -> an MDN policy -> evaluated beside the expert, in seconds.

    python examples/quickstart.py [DIR]      # default DIR: runs/quickstart; a rerun reuses what is there

The sizes are tiny so that it runs in seconds; ``ilkit demo`` runs the same loop at full size.
"""

import sys
from pathlib import Path

import gymnasium as gym

import ilkit

root = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/quickstart")

# --- the block docs/guide/python.md shows (a test keeps them the same) ---
demos = ilkit.collect.ensure_demos("fork", root / "demos", 10)  # 10 expert episodes (collects only what is missing)
run = root / "mdn"
if not run.exists():  # ilkit.train refuses a run directory that holds files
    policy, result = ilkit.train(demos, run, policy="mdn", chunk=8, steps=200, batch_size=64, progress=False)
    print(f"trained in {result.seconds:.1f}s, final loss {result.losses[-1]:.3f}")
policy = ilkit.load_policy(run)
report, episodes = ilkit.evaluate(run, episodes=10, seed=1000)  # on the training env, seeds 1000..1009
expert, _ = ilkit.evaluate(env="fork", expert="scripted", episodes=10, seed=1000)
print(f"mdn success {report.success_rate:.2f} (failed seeds {report.failed_seeds}), expert {expert.success_rate:.2f}")

env = gym.make("ilkit/Fork-v0")  # import ilkit registered the built-in envs with Gymnasium
obs, info = env.reset(seed=0)
print(f"{len(ilkit.Dataset(root / 'demos'))} demos; ilkit/Fork-v0 observation {obs.shape}, policy {policy.config.head}")
# --- end of the block ---

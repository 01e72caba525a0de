"""``ilkit demo``: the whole loop on the built-in Fork env, no downloads.

Collect expert demos (half pass left, half right) -> train BC-MSE and the best expressive head (mdn, see
docs/BENCHMARKS.md) with the same budget -> evaluate each and the expert on the same seeds -> print a
table, save the rollout figure, and the histogram of each policy's sampled first steering at the state
where the demos split (``fork_decision_state``): bc-mse answers the average, bc-mdn one side or the other.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.collect import ensure_demos
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_expert, evaluate_policy
from ilkit.eval.plots import fork_decision_actions, fork_decision_state, save_action_histograms, save_fork_rollouts
from ilkit.eval.report import table

DEMO_POLICIES = ("mse", "mdn")
DEMO_CHUNK = 8  # both heads predict 8-step chunks executed open loop (commitment; see docs/BENCHMARKS.md)
COLUMNS = ["agent", "success_rate", "collision_rate", "left_fraction", "right_fraction", "mean_return", "train_seconds"]


def run_demo(out: str | Path, *, demos: int = 100, steps: int = 3000, episodes: int = 100, seed: int = 0,
             policies: tuple[str, ...] = DEMO_POLICIES, chunk: int = DEMO_CHUNK) -> tuple[list[dict[str, Any]], str]:
    """Runs the demo; returns the table rows and the text to print."""
    bad = [f"--{k} {v}" for k, v in (("demos", demos), ("steps", steps), ("episodes", episodes)) if v < 1]
    if bad:
        raise IlkitError(f"ilkit demo: {', '.join(bad)}: counts must be >= 1")
    out = Path(out)
    ds = ensure_demos("fork", out / "fork-demos", demos)
    fork_state, demo_actions = fork_decision_state(), fork_decision_actions(ds)
    eval_seed = 10_000 + seed
    expert_report, expert_results = evaluate_expert("fork", episodes, seed=eval_seed)
    rows = [{**expert_report.to_json(), "agent": "expert", "train_seconds": None}]
    panels = {"expert": expert_results[:50]}
    samples: dict[str, np.ndarray] = {}
    for name in policies:
        policy, res = train_on_dataset(ds, name, TrainConfig(steps=steps, seed=seed), out / f"run-{name}", chunk=chunk)
        report, results = evaluate_policy(policy, "fork", episodes, seed=eval_seed)
        rows.append({**report.to_json(), "agent": f"bc-{name}", "train_seconds": res.seconds})
        panels[f"bc-{name}"] = results[:50]
        obs = torch.from_numpy(np.repeat(fork_state[None, None], policy.config.n_obs, axis=1))
        samples[f"bc-{name}"] = policy.sample(obs, 1000, generator=torch.Generator().manual_seed(0))[0, :, 0, 0].numpy()
    fig = save_fork_rollouts(panels, out / "rollouts.png")
    hist = save_action_histograms(samples, demo_actions, out / "histograms.png")
    text = "\n".join([
        f"Fork: {len(ds)} expert demos ({ds.num_steps} steps), {episodes} evaluation episodes each (seeds {eval_seed}..), "
        f"chunk {chunk}, {steps} training steps per policy.",
        table(rows, COLUMNS),
        "bc-mse regresses the mean of full-left and full-right steering at the fork (straight ahead) and hits the obstacle;",
        "bc-mdn keeps both modes and commits to one per sampled chunk.",
        f"rollout figure: {fig}",
        f"histogram figure (1,000 sampled first steering actions on the centre line at the expert's decision distance, "
        f"vs the demos' swerves): {hist}",
    ])
    return rows, text

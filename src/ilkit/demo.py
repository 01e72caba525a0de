"""``ilkit demo``: the whole loop on the built-in Fork env, no downloads.

Collect expert demos (half pass left, half right) -> train BC heads -> evaluate each and the expert on
the same seeds -> print a table and save the rollout figure.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.collect import collect
from ilkit.data import Dataset
from ilkit.eval import evaluate_expert, evaluate_policy
from ilkit.eval.plots import save_fork_rollouts
from ilkit.eval.report import table

DEMO_POLICIES = ("mse",)
COLUMNS = ["agent", "success_rate", "collision_rate", "left_fraction", "right_fraction", "mean_return", "train_seconds"]


def run_demo(out: str | Path, *, demos: int = 100, steps: int = 3000, episodes: int = 100, seed: int = 0,
             policies: tuple[str, ...] = DEMO_POLICIES) -> tuple[list[dict[str, Any]], str]:
    """Runs the demo; returns the table rows and the text to print."""
    out = Path(out)
    data_dir = out / "fork-demos"
    ds = Dataset(data_dir) if (data_dir / "meta" / "info.json").exists() else None
    if ds is None or len(ds) < demos:
        collect("fork", data_dir, demos - (len(ds) if ds else 0), seed=seed + len(ds or []))
        ds = Dataset(data_dir)
    eval_seed = 10_000 + seed
    expert_report, expert_results = evaluate_expert("fork", episodes, seed=eval_seed)
    rows = [{**expert_report.to_json(), "agent": "expert", "train_seconds": None}]
    panels = {"expert": expert_results[:50]}
    for name in policies:
        policy, res = train_on_dataset(ds, name, TrainConfig(steps=steps, seed=seed), out / f"run-{name}")
        report, results = evaluate_policy(policy, "fork", episodes, seed=eval_seed)
        rows.append({**report.to_json(), "agent": f"bc-{name}", "train_seconds": res.seconds})
        panels[f"bc-{name}"] = results[:50]
    fig = save_fork_rollouts(panels, out / "rollouts.png")
    text = "\n".join([
        f"Fork: {len(ds)} expert demos ({ds.num_steps} steps), {episodes} evaluation episodes each (seeds {eval_seed}..).",
        table(rows, COLUMNS),
        f"rollout figure: {fig}",
    ])
    return rows, text

"""``ilkit bench multimodal``: every head on the Fork, with the same demos, budget and backbone.

The Fork expert passes left or right at random and decides late, so at its decision point the demos
hold two actions (full left, full right) for one state. A head that averages them drives into the
obstacle; a head that can represent both must also *commit* to one within a step, because the expert
leaves no time for hesitation. Per head this reports success, collision, the left/right split of the
successes, train wall time, inference time per decision (batch 1, median) and parameter count, and
draws 1,000 sampled first steering actions at the decision state (``fork_decision_state``) beside the
demos' actions at their own swerve.
"""

from __future__ import annotations

import json
import statistics
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.algos.bc import check_settings
from ilkit.collect import ensure_demos
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_expert, evaluate_policy
from ilkit.eval.plots import DISCRETE_STEERING, fork_decision_actions, fork_decision_state, save_action_histograms, save_fork_rollouts
from ilkit.eval.report import fmt, table
from ilkit.policies import HEADS, Policy

CONTINUOUS = ("mse", "gaussian", "mdn", "ar", "diffusion", "flow")
DISCRETE = ("categorical",)
TARGET_HEADS = ("mdn", "ar", "diffusion", "flow")
COLUMNS = ["policy", "env", "success_rate", "collision_rate", "left_fraction", "right_fraction", "ms_per_decision",
           "train_seconds", "params"]


@dataclass
class MultimodalConfig:
    """One budget for every head: same demos, steps, batch, backbone, chunk and executor."""

    demos: int = 100
    """Expert episodes per env (seeds 0..demos-1)."""
    steps: int = 3000
    """Gradient steps per head."""
    batch_size: int = 256
    """Windows per batch."""
    chunk: int = 8
    """Actions per prediction; open-loop execution commits to a sampled chunk for ``chunk`` steps."""
    execute: str = "open-loop"
    """Executor used in evaluation."""
    hidden: int = 256
    """Backbone width (the same for every head)."""
    depth: int = 3
    """Backbone residual blocks."""
    episodes: int = 100
    """Evaluation episodes per head (seeds 10_000 + ...)."""
    seed: int = 0
    """Training seed."""
    heads: tuple[str, ...] = CONTINUOUS + DISCRETE
    """Heads to run; continuous ones on ``fork``, discrete ones on ``fork-discrete``."""
    head_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per-head options (e.g. ``{"ar": {"arch": "transformer"}}``); a head not named here runs with its defaults."""

    def __post_init__(self) -> None:
        unknown = [h for h in self.heads if h not in HEADS]
        if unknown:
            raise IlkitError(f"bench multimodal: unknown head(s) {', '.join(unknown)}: use {', '.join(HEADS)}")
        stray = [h for h in self.head_kwargs if h not in HEADS]
        if stray:
            raise IlkitError(f"bench multimodal: --head-kwargs for unknown head(s) {', '.join(stray)}: use {', '.join(HEADS)}")
        if self.episodes < 1 or self.demos < 1:
            raise IlkitError(f"bench multimodal: --episodes and --demos must be >= 1, got {self.episodes}, {self.demos}")
        TrainConfig(steps=self.steps, batch_size=self.batch_size)
        for h in self.heads:  # every head's options, before the first demo is collected
            try:
                check_settings(h, execute=self.execute, chunk=self.chunk, hidden=self.hidden, depth=self.depth,
                               head_kwargs=self.head_kwargs.get(h, {}))
            except IlkitError as e:
                raise IlkitError(f"bench multimodal: {e}") from None


def ms_per_decision(policy: Policy, obs: np.ndarray, repeats: int = 50) -> float:
    """Median wall time of one decision (a fresh chunk query, batch of one) through a Controller."""
    from ilkit.execute.controller import Controller

    ctrl = Controller(policy, num_envs=1, execute="receding:1", seed=0)  # receding:1 queries on every act
    batch = obs[None]
    ctrl.act(batch)  # warm-up
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        ctrl.act(batch)
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def run_multimodal(out: str | Path, cfg: MultimodalConfig, log=print) -> dict[str, Any]:
    """Trains and evaluates every head; writes results.json and both figures into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tcfg = TrainConfig(steps=cfg.steps, batch_size=cfg.batch_size, seed=cfg.seed, progress=False)
    eval_seed = 10_000
    rows: list[dict[str, Any]] = []
    panels: dict[str, Any] = {}
    samples: dict[str, np.ndarray] = {}
    state = fork_decision_state()  # the same observation on fork and fork-discrete
    demo_actions = fork_decision_actions(ensure_demos("fork", out / "fork-demos", cfg.demos))
    expert, expert_eps = evaluate_expert("fork", cfg.episodes, seed=eval_seed)
    rows.append({"policy": "expert", "env": "fork", "success_rate": expert.success_rate, "collision_rate": expert.collision_rate,
                 "left_fraction": expert.left_fraction, "right_fraction": expert.right_fraction, "ms_per_decision": None,
                 "train_seconds": None, "params": None, "head_kwargs": None})
    panels["expert"] = expert_eps[:50]
    for name in cfg.heads:
        env = "fork-discrete" if HEADS[name].discrete else "fork"
        ds = ensure_demos(env, out / f"{env}-demos", cfg.demos)
        log(f"[multimodal] {name} on {env}: training {cfg.steps} steps ...")
        kwargs = cfg.head_kwargs.get(name, {})
        policy, res = train_on_dataset(ds, name, tcfg, out / f"run-{name}", chunk=cfg.chunk, hidden=cfg.hidden,
                                       depth=cfg.depth, execute=cfg.execute, head_kwargs=kwargs)
        report, eps = evaluate_policy(policy, env, cfg.episodes, seed=eval_seed, execute=cfg.execute)
        obs = torch.from_numpy(np.repeat(state[None, None], policy.config.n_obs, axis=1))
        first = policy.sample(obs, 1000, generator=torch.Generator().manual_seed(0))[0, :, 0, 0].numpy()  # (1000,)
        samples[name if env == "fork" else f"{name} ({env})"] = DISCRETE_STEERING[first] if HEADS[name].discrete else first
        panels[name] = eps[:50]
        row = {"policy": name, "env": env, "success_rate": report.success_rate, "collision_rate": report.collision_rate,
               "left_fraction": report.left_fraction, "right_fraction": report.right_fraction,
               "ms_per_decision": ms_per_decision(policy, state), "train_seconds": res.seconds, "params": policy.num_params(),
               "head_kwargs": kwargs}
        rows.append(row)
        # written after every head, so a long run that is stopped still leaves what it measured
        (out / "results.json").write_text(json.dumps({"bench": "multimodal", "partial": True, "config": asdict(cfg),
                                                      "rows": rows}, indent=2) + "\n")
        log(f"[multimodal] {name}: success {row['success_rate']:.2f}, collision {row['collision_rate']:.2f}, "
            f"left {row['left_fraction']:.2f} ({res.seconds:.0f}s training)")
    hist = save_action_histograms(samples, demo_actions, out / "fork_histograms.png")
    rollouts = save_fork_rollouts(panels, out / "fork_rollouts.png")
    result = {"bench": "multimodal", "config": asdict(cfg), "rows": rows, "targets": check_targets(rows),
              "figures": {"histograms": str(hist), "rollouts": str(rollouts)}}
    (out / "results.json").write_text(json.dumps(result, indent=2) + "\n")
    return result


def check_targets(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The issue's targets as pass/fail: expressive heads >= 95% success with each side >= 30%; mse collides >= 30%."""
    by = {r["policy"]: r for r in rows}
    out = []
    for name in TARGET_HEADS:
        if name in by:
            r = by[name]
            ok = r["success_rate"] >= 0.95 and min(r["left_fraction"], r["right_fraction"]) >= 0.30
            out.append({"target": f"{name}: success >= 0.95 and each side >= 0.30 of successes", "passed": ok,
                        "measured": f"success {fmt(r['success_rate'])}, left {fmt(r['left_fraction'])}, right {fmt(r['right_fraction'])}"})
    if "mse" in by:
        r = by["mse"]
        out.append({"target": "mse: collision rate >= 0.30 (averaging the two sides drives straight)",
                    "passed": r["collision_rate"] >= 0.30, "measured": f"collision {fmt(r['collision_rate'])}"})
    return out


def format_report(result: dict[str, Any]) -> str:
    """The table, the targets as PASS/FAIL lines, and where the files went."""
    c = result["config"]
    lines = [f"multimodal: {c['demos']} demos, {c['steps']} steps x batch {c['batch_size']}, backbone {c['hidden']}x{c['depth']}, "
             f"chunk {c['chunk']} ({c['execute']}), {c['episodes']} eval episodes per head",
             table(result["rows"], COLUMNS), ""]
    lines += [f"options: {h} {' '.join(f'{k}={v}' for k, v in kw.items())}" for h, kw in c["head_kwargs"].items() if h in c["heads"]]
    lines += [f"{'PASS' if t['passed'] else 'FAIL'}  {t['target']}  ({t['measured']})" for t in result["targets"]]
    lines += ["", "mse averages the demos' full-left and full-right steering at the fork into 'straight ahead', so it "
              "reaches the obstacle still undecided; it survives only where a small start asymmetry tips it to one side.",
              f"figures: {result['figures']['histograms']}, {result['figures']['rollouts']}"]
    return "\n".join(lines)

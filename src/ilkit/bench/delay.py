"""``ilkit bench delay``: success and smoothness against the inference delay, for each delay executor.

Collects expert demos of one env once, trains one policy per head (default: flow, and mse for contrast),
and evaluates each under every executor of ``ilkit.execute.delay`` (wait, skip, async, rtc) at every
inference delay D, on the same seeded episodes. ``rtc`` runs only for heads that can inpaint (flow,
diffusion); its rows are skipped for the others. Rows report:

    success_rate     episodes that reach the goal
    collision_rate   episodes that end on the obstacle (fork-style envs)
    smoothness       mean ||a_t - a_{t-1}|| over consecutive steps within episodes
    switch_jump      the same mean over the steps where a new chunk takes over (t = M, 2M, ...)
    within_jump      the same mean over every other step (the chunks' own roughness)
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ilkit.errors import IlkitError

COLUMNS = ["policy", "delay", "executor", "success_rate", "collision_rate", "smoothness", "switch_jump", "within_jump",
           "mean_length"]


@dataclass
class DelayConfig:
    """What ``ilkit bench delay`` runs; every field is a CLI option (``--set``)."""

    env: str = "fork"
    """ENV name (with a scripted expert for the demos)."""
    policies: tuple[str, ...] = ("flow", "mse")
    """Heads, one policy each; rtc rows only for those that inpaint (flow, diffusion)."""
    delays: tuple[int, ...] = (0, 2, 4, 8)
    """Inference delays D in env steps (each <= every executor's M and < chunk)."""
    executors: tuple[str, ...] = ("wait", "skip", "async", "rtc")
    """Executor specs of ``ilkit.execute.delay``; bare names replan every k/2 steps."""
    chunk: int = 16
    """Chunk length k of every policy."""
    demos: int = 100
    """Expert demos."""
    steps: int = 3000
    """Training steps per policy."""
    hidden: int = 128
    """Backbone width (the heads' own networks keep their defaults)."""
    depth: int = 2
    """Backbone residual blocks."""
    episodes: int = 100
    """Evaluation episodes per (policy, delay, executor)."""
    num_envs: int = 16
    """Envs stepped together (policy queries are batched over them)."""
    seed: int = 0
    """Seeds demos, training and evaluation."""
    out: Path = Path("runs/bench-delay")
    """Where the demos and the runs go."""

    def __post_init__(self) -> None:
        from ilkit.algos.bc import check_settings
        from ilkit.execute.executors import make_executor
        from ilkit.policies.registry import HEADS

        for name, v in (("demos", self.demos), ("steps", self.steps), ("episodes", self.episodes), ("num_envs", self.num_envs)):
            if v < 1:
                raise IlkitError(f"bench delay: {name} must be >= 1, got {v}")
        if not self.policies or not self.delays or not self.executors:
            raise IlkitError("bench delay: give at least one policy, one delay and one executor")
        for head in self.policies:
            if head not in HEADS:
                raise IlkitError(f"bench delay: policy {head!r} is not a head: use one of {', '.join(HEADS)}")
            check_settings(head, chunk=self.chunk, hidden=self.hidden, depth=self.depth)
        if any(d < 0 for d in self.delays):
            raise IlkitError(f"bench delay: delays must be >= 0 env steps, got {list(self.delays)}")
        for spec in self.executors:
            for d in self.delays:
                make_executor(spec, self.chunk, delay=d)  # every (spec, D) before minutes of training


def jumps(actions: Sequence[np.ndarray], every: int) -> tuple[float, float, float]:
    """Per-episode actions (T, Da) and the switch period M -> mean ||a_t - a_{t-1}|| over all steps t >= 1,
    over the switch steps t = M, 2M, ... only, and over the other steps."""
    allj, switch, within = [], [], []
    for a in actions:
        if len(a) < 2:
            continue
        d = np.linalg.norm(np.diff(np.asarray(a, np.float64).reshape(len(a), -1), axis=0), axis=-1)  # d[t-1] = ||a_t - a_t-1||
        t = np.arange(1, len(a))
        at_switch = t % every == 0
        allj.append(d)
        switch.append(d[at_switch])
        within.append(d[~at_switch])

    def mean(parts: list[np.ndarray]) -> float:
        x = np.concatenate(parts) if parts else np.empty(0)
        return float(x.mean()) if len(x) else 0.0

    return mean(allj), mean(switch), mean(within)


def can_inpaint(head: str) -> bool:
    """Whether ``rtc`` applies: the head samples with some steps frozen."""
    from ilkit.policies.registry import HEADS

    return hasattr(HEADS[head], "inpaint") and not HEADS[head].discrete


def run_delay(cfg: DelayConfig, log: Callable[[str], None] = lambda s: None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Runs the benchmark; returns its rows and a summary (training seconds, skipped cells, wall time)."""
    from ilkit.algos import TrainConfig, train_on_dataset
    from ilkit.collect import ensure_demos
    from ilkit.eval import evaluate_policy
    from ilkit.execute.executors import make_executor

    start = time.perf_counter()
    tag = cfg.env.replace("/", "_")
    ds = ensure_demos(cfg.env, cfg.out / f"{tag}-demos", cfg.demos, seed=cfg.seed)
    rows: list[dict[str, Any]] = []
    train_seconds: dict[str, float] = {}
    skipped: list[str] = []
    for head in cfg.policies:
        tc = TrainConfig(steps=cfg.steps, seed=cfg.seed, progress=False)
        # exactly the first ``demos`` episodes, even if an earlier run left a bigger dataset in ``out``
        policy, res = train_on_dataset(ds, head, tc, cfg.out / f"{tag}-{head}-k{cfg.chunk}", episodes=list(range(cfg.demos)),
                                       chunk=cfg.chunk, hidden=cfg.hidden, depth=cfg.depth)
        train_seconds[head] = res.seconds
        log(f"trained {head} k={cfg.chunk} in {res.seconds:.0f}s")
        for spec in cfg.executors:
            if spec.partition(":")[0] == "rtc" and not can_inpaint(head):
                skipped.append(f"{head} {spec}: the head has no sampler to inpaint")
                continue
            for d in cfg.delays:
                ex = make_executor(spec, cfg.chunk, delay=d)
                report, results = evaluate_policy(policy, cfg.env, cfg.episodes, seed=10_000 + cfg.seed, execute=spec,
                                                  num_envs=cfg.num_envs, inference_delay=d)
                smooth, switch, within = jumps([r.actions for r in results], ex.steps)
                rows.append({"policy": head, "delay": d, "executor": ex.spec, "success_rate": report.success_rate,
                             "collision_rate": report.collision_rate, "smoothness": smooth, "switch_jump": switch,
                             "within_jump": within, "mean_length": report.mean_length})
                log(f"  {head} D={d} {spec}: success {report.success_rate:.2f}, switch jump {switch:.3f}")
    summary = {"env": cfg.env, "chunk": cfg.chunk, "episodes": cfg.episodes, "train_seconds": train_seconds,
               "skipped": skipped, "wall_seconds": time.perf_counter() - start}
    return rows, summary


def grid(rows: list[dict[str, Any]], value: str = "success_rate") -> list[dict[str, Any]]:
    """One row per (policy, executor), one column ``D=d`` per delay, holding ``value``."""
    grid: dict[tuple[str, str], dict[str, Any]] = {}
    for r in rows:
        g = grid.setdefault((r["policy"], r["executor"]), {"policy": r["policy"], "executor": r["executor"]})
        g[f"D={r['delay']}"] = r[value]
    return list(grid.values())


def render_text(rows: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    """The full table, success and switch jump as (policy, executor) x D grids, skipped cells, wall time."""
    from ilkit.eval.report import table

    delays = [f"D={d}" for d in sorted({r["delay"] for r in rows})]
    lines = [table(rows, COLUMNS), "", "success rate:", table(grid(rows), ["policy", "executor", *delays]),
             "", "mean jump ||a_t - a_t-1|| at chunk switches:",
             table(grid(rows, "switch_jump"), ["policy", "executor", *delays]), ""]
    lines += [f"skipped {s}" for s in summary["skipped"]]
    lines.append(f"{summary['env']}, chunk {summary['chunk']}, {summary['episodes']} episodes per cell; "
                 f"{summary['wall_seconds']:.0f}s in all")
    return "\n".join(lines)

"""``ilkit bench training``: training samples/s per head, the loader alone, and time to quality.

Three parts, each in one run on this machine:

    heads      every head trained by ``ilkit.algos.bc.train`` (the loop ``ilkit train`` runs) for ``steps``
               gradient steps on synthetic windows of fixed shapes: samples_per_s = steps x batch / seconds
               (after ``warmup`` steps; the fastest of ``repeats`` runs), per chunk length; plus a ``reference`` row, mse at
               the size and batch of imitation's BC default, to set beside imitation's figure
    loader     the sampler and ``Windows.batch`` alone, no model: windows_per_s at every (chunk, n_obs)
    quality    for each target (an env, a head, demos and the success it must reach), policies trained
               with an ascending ladder of step budgets, each evaluated; the first budget that reaches
               the target and its wall seconds (training, and training plus evaluation) are the row

Rows carry ``part`` (heads | loader | quality); ``run_training`` returns them with a summary (the loader
target verdict, the threads, wall seconds).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from ilkit.errors import IlkitError

HEAD_COLUMNS = ["policy", "chunk", "batch", "hidden", "depth", "params", "samples_per_s", "ms_per_step"]
LOADER_COLUMNS = ["chunk", "n_obs", "batch", "windows_per_s", "us_per_batch"]
QUALITY_COLUMNS = ["env", "policy", "demos", "target", "steps", "success_rate", "reached", "train_seconds", "seconds_to_quality"]


@dataclass
class QualityTarget:
    """A success rate one recipe must reach, and the step budgets tried in order until it does."""

    env: str = "fork"
    head: str = "mdn"
    demos: int = 100
    chunk: int = 8
    hidden: int = 256
    depth: int = 3
    success: float = 0.95
    budgets: list[int] = field(default_factory=lambda: [250, 500, 1000, 2000, 3000])
    episodes: int = 100
    metaworld_obs: str = "relative"
    """The Meta-World observation view (``ilkit bench suite``'s ``metaworld_obs``); other envs ignore it."""


@dataclass
class TrainingBenchConfig:
    """What one ``ilkit bench training`` run measures."""

    heads: list[str] = field(default_factory=lambda: ["mse", "gaussian", "mdn", "categorical", "ar", "diffusion", "flow"])
    chunks: list[int] = field(default_factory=lambda: [1, 16])
    obs_dim: int = 39
    action_dim: int = 4
    choices: int = 3
    """Discrete actions for categorical."""
    hidden: int = 256
    depth: int = 3
    batch: int = 256
    steps: int = 60
    """Timed gradient steps per head row (after ``warmup``)."""
    warmup: int = 5
    repeats: int = 2
    """Timed runs of ``steps`` per head row; the fastest counts (the others lost time to something else)."""
    reference: dict[str, Any] = field(default_factory=lambda: {"hidden": 32, "depth": 1, "batch": 32, "samples_per_s": 14400.0,
                                                                "what": "imitation's BC, 32 x 32 MLP, batch 32"})
    """An mse row at this hidden/depth/batch, beside a figure measured for another library on this machine."""
    loader_steps: int = 100_000
    """Synthetic steps (episodes of ``loader_episode_length``) the loader draws from."""
    loader_episode_length: int = 200
    loader_n_obs: list[int] = field(default_factory=lambda: [1, 2])
    loader_batches: int = 300
    loader_target: float = 1_000_000.0
    """Windows/s the loader must reach at every (chunk, n_obs) row."""
    quality: list[QualityTarget] = field(default_factory=lambda: [
        QualityTarget(),
        QualityTarget(env="metaworld/push-v3", head="mse", demos=10, chunk=1, success=0.95, budgets=[250, 500, 1000, 2000],
                      episodes=50)])
    threads: int = 2
    seed: int = 0
    out: str = "runs/bench-training"
    """Where the quality part's demos and runs go."""

    def __post_init__(self) -> None:
        from ilkit.algos.bc import check_settings
        from ilkit.policies.registry import HEADS

        self.quality = [q if isinstance(q, QualityTarget) else QualityTarget(**q) for q in self.quality]
        bad = [h for h in self.heads if h not in HEADS]
        if bad:
            raise IlkitError(f"bench training: head {bad[0]!r} is not one of {', '.join(HEADS)}")
        for name in ("obs_dim", "action_dim", "hidden", "depth", "batch", "steps", "repeats", "threads", "loader_steps",
                     "loader_episode_length", "loader_batches"):
            if getattr(self, name) < 1:
                raise IlkitError(f"bench training: {name} must be >= 1, got {getattr(self, name)}")
        if not self.chunks or min(self.chunks) < 1 or not self.loader_n_obs or min(self.loader_n_obs) < 1:
            raise IlkitError(f"bench training: chunks and loader_n_obs must be integers >= 1, got {self.chunks}, {self.loader_n_obs}")
        for q in self.quality:
            if q.head not in HEADS:
                raise IlkitError(f"bench training: quality head {q.head!r} is not one of {', '.join(HEADS)}")
            check_settings(q.head, chunk=q.chunk, hidden=q.hidden, depth=q.depth)
            if not q.budgets or sorted(q.budgets) != list(q.budgets) or min(q.budgets) < 1:
                raise IlkitError(f"bench training: quality budgets for {q.env} must ascend from >= 1, got {q.budgets}")
            if not 0.0 < q.success <= 1.0 or q.demos < 1 or q.episodes < 1:
                raise IlkitError(f"bench training: quality target for {q.env}: success in (0, 1], demos and episodes >= 1")


# ---- synthetic data ----------------------------------------------------------------------------------------
def synthetic_steps(n: int, episode_length: int, obs_dim: int, action_dim: int, choices: int | None, seed: int) -> Any:
    """``StepArrays`` of ``n`` random steps in episodes of ``episode_length`` (the last one shorter)."""
    from ilkit.data.dataset import StepArrays
    from ilkit.data.schema import EpisodeMeta

    rng = np.random.default_rng(seed)
    lengths = [episode_length] * (n // episode_length) + ([n % episode_length] if n % episode_length else [])
    metas = [EpisodeMeta(index=i, length=length) for i, length in enumerate(lengths)]
    episode = np.repeat(np.arange(len(lengths)), lengths)
    action = (rng.integers(0, choices, size=(n, 1)) if choices else rng.uniform(-1, 1, size=(n, action_dim)).astype(np.float32))
    return StepArrays(obs=rng.standard_normal((n, obs_dim)).astype(np.float32), action=action, episode=episode, metas=metas)


# ---- the parts ---------------------------------------------------------------------------------------------
def head_row(cfg: TrainingBenchConfig, head: str, chunk: int, hidden: int, depth: int, batch: int) -> dict[str, Any]:
    """One head's training throughput through ``bc.train``: warm-up steps, then ``steps`` timed ones."""
    from ilkit.algos.bc import TrainConfig, fit_normalizer, train
    from ilkit.data.windows import Windows
    from ilkit.policies import HEADS, PolicyConfig, build_policy

    discrete = HEADS[head].discrete
    steps = synthetic_steps(20_000, cfg.loader_episode_length, cfg.obs_dim, cfg.action_dim, cfg.choices if discrete else None, cfg.seed)
    pcfg = PolicyConfig(head=head, chunk=chunk, hidden=hidden, depth=depth, obs_shape=(cfg.obs_dim,),
                        action_dim=1 if discrete else cfg.action_dim, action_choices=cfg.choices if discrete else None)
    torch.manual_seed(cfg.seed)
    policy = build_policy(pcfg, fit_normalizer(steps, discrete))
    windows = Windows(steps, chunk=chunk)
    warm = TrainConfig(steps=cfg.warmup, batch_size=batch, seed=cfg.seed, progress=False, warmup_steps=1)
    train(policy, windows, warm)
    seconds = min(train(policy, windows, TrainConfig(steps=cfg.steps, batch_size=batch, seed=cfg.seed + 1 + i, progress=False,
                                                     warmup_steps=1)).seconds for i in range(cfg.repeats))
    return {"part": "heads", "policy": head, "chunk": chunk, "batch": batch, "hidden": hidden, "depth": depth,
            "params": policy.num_params(), "samples_per_s": round(cfg.steps * batch / seconds),
            "ms_per_step": float(f"{seconds / cfg.steps * 1e3:.3g}")}


def loader_row(cfg: TrainingBenchConfig, chunk: int, n_obs: int) -> dict[str, Any]:
    """Windows/s of sampling indices and gathering them (``Windows.batch``), with no model."""
    from ilkit.data.windows import Windows

    steps = synthetic_steps(cfg.loader_steps, cfg.loader_episode_length, cfg.obs_dim, cfg.action_dim, None, cfg.seed)
    windows = Windows(steps, n_obs=n_obs, chunk=chunk)
    gen = torch.Generator().manual_seed(cfg.seed)
    for _ in range(5):
        windows.batch(torch.randint(0, len(windows), (cfg.batch,), generator=gen))
    start = time.perf_counter()
    for _ in range(cfg.loader_batches):
        windows.batch(torch.randint(0, len(windows), (cfg.batch,), generator=gen))
    seconds = time.perf_counter() - start
    return {"part": "loader", "chunk": chunk, "n_obs": n_obs, "batch": cfg.batch,
            "windows_per_s": round(cfg.loader_batches * cfg.batch / seconds),
            "us_per_batch": float(f"{seconds / cfg.loader_batches * 1e6:.3g}")}


def quality_rows(cfg: TrainingBenchConfig, q: QualityTarget, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """One row per budget tried, in order, stopping at the first that reaches ``q.success``."""
    from ilkit.algos import TrainConfig, train_on_dataset
    from ilkit.bench.suite import metaworld_view
    from ilkit.collect import ensure_demos
    from ilkit.eval import evaluate_policy

    env_kwargs, obs_dims = metaworld_view(q.env, q.metaworld_obs)
    tag = q.env.replace("/", "_")
    ds = ensure_demos(q.env, Path(cfg.out) / f"{tag}-demos{''.join(f'-{k}-{v}' for k, v in sorted(env_kwargs.items()))}", q.demos,
                      seed=cfg.seed, env_kwargs=env_kwargs, num_envs=1)
    rows: list[dict[str, Any]] = []
    spent = 0.0
    for budget in q.budgets:
        started = time.perf_counter()
        policy, res = train_on_dataset(ds, q.head, TrainConfig(steps=budget, seed=cfg.seed, progress=False), None,
                                       episodes=list(range(q.demos)), chunk=q.chunk, hidden=q.hidden, depth=q.depth, obs_dims=obs_dims)
        report, _ = evaluate_policy(policy, q.env, q.episodes, seed=10_000 + cfg.seed, env_kwargs=env_kwargs,
                                    num_envs=min(16, q.episodes))
        spent += time.perf_counter() - started
        reached = report.success_rate >= q.success
        rows.append({"part": "quality", "env": q.env, "policy": q.head, "demos": q.demos, "target": q.success, "steps": budget,
                     "success_rate": report.success_rate, "reached": reached, "train_seconds": round(res.seconds, 1),
                     "seconds_to_quality": round(spent, 3)})
        log(f"{q.env} {q.head} {budget} steps: success {report.success_rate:.2f} ({res.seconds:.0f} s training)")
        if reached:
            break
    return rows


def run_training(cfg: TrainingBenchConfig, log: Callable[[str], None] = lambda s: None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Every part's rows and the summary (threads, the loader verdict, time to quality per target, wall seconds)."""
    from ilkit.policies import HEADS

    torch.set_num_threads(cfg.threads)
    start = time.perf_counter()
    rows: list[dict[str, Any]] = []
    for head in cfg.heads:
        for chunk in cfg.chunks:
            rows.append(head_row(cfg, head, chunk, cfg.hidden, cfg.depth, cfg.batch))
            log(f"train {head} chunk {chunk}: {rows[-1]['samples_per_s']:,} samples/s")
    ref = cfg.reference
    if ref:
        rows.append({**head_row(cfg, "mse", 1, int(ref["hidden"]), int(ref["depth"]), int(ref["batch"])), "policy": "mse (reference size)"})
    for chunk in cfg.chunks:
        for n_obs in cfg.loader_n_obs:
            rows.append(loader_row(cfg, chunk, n_obs))
            log(f"loader chunk {chunk} n_obs {n_obs}: {rows[-1]['windows_per_s']:,} windows/s")
    for q in cfg.quality:
        rows += quality_rows(cfg, q, log)
    loader = [r["windows_per_s"] for r in rows if r["part"] == "loader"]
    slowest_head = min((r["samples_per_s"] for r in rows if r["part"] == "heads" and r["policy"] in HEADS), default=None)
    summary = {
        "threads": cfg.threads,
        "loader_target": {"status": "PASS" if loader and min(loader) >= cfg.loader_target else "FAIL",
                          "detail": f"slowest loader row {min(loader):,} windows/s against {cfg.loader_target:,.0f}" if loader else "no rows",
                          "times_slowest_head": round(min(loader) / slowest_head, 1) if loader and slowest_head else None},
        "reference": ref or None,
        "quality": [{"env": q.env, "policy": q.head, "target": q.success,
                     **next(({"steps": r["steps"], "seconds_to_quality": r["seconds_to_quality"]} for r in rows
                             if r["part"] == "quality" and r["env"] == q.env and r["policy"] == q.head and r["reached"]),
                            {"steps": None, "seconds_to_quality": None})} for q in cfg.quality],
        "wall_seconds": round(time.perf_counter() - start, 1),
    }
    return rows, summary


def render_text(rows: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    """The three tables, the loader verdict, the reference figure and time to quality."""
    from ilkit.eval.report import table

    part = lambda name: [r for r in rows if r["part"] == name]  # noqa: E731
    lines = [f"bench training on {summary['threads']} threads", "", "training throughput:", table(part("heads"), HEAD_COLUMNS)]
    if summary["reference"]:
        ref = summary["reference"]
        lines.append(f"reference: {ref['what']}: {ref['samples_per_s']:,.0f} samples/s (measured outside this run)")
    lines += ["", "the loader alone:", table(part("loader"), LOADER_COLUMNS),
              f"{summary['loader_target']['status']} loader >= target ({summary['loader_target']['detail']})"]
    if part("quality"):
        lines += ["", "time to quality:", table(part("quality"), QUALITY_COLUMNS)]
        for q in summary["quality"]:
            got = f"{q['seconds_to_quality']} s ({q['steps']} steps)" if q["steps"] else "not reached"
            lines.append(f"{q['env']} {q['policy']} success >= {q['target']}: {got}")
    lines.append(f"{summary['wall_seconds']:.0f} s in all")
    return "\n".join(lines)

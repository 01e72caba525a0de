"""``ilkit bench speed``: milliseconds per decision of every head, against this machine's FLOP bound.

Each ilkit row is one untrained policy of the default sizes (or the config's), built for a vector
observation of ``obs_dim`` and an action of ``action_dim`` (categorical: ``choices`` discrete actions),
timed through ``Policy.predict_action_chunk`` on a raw observation batch of ``batch`` rows, in eval mode:

    ms_per_decision    median wall time of one call (one chunk per row of the batch)
    ms_per_step        ms_per_decision / the steps executed of the chunk (``executed``, or the whole chunk)
    params, flops      parameters; FLOPs of one decision (``torch.utils.flop_counter``: matmuls, attention)
    flop_bound_ratio   ms_per_decision / (flops / the matmul GFLOP/s measured in the same run): 1 is the bound

diffusion and flow get a row per sampler step count (``steps``). ``target`` adds the row of the speed
target (flow with a hidden x depth backbone). LeRobot's diffusion and ACT rows come from
``lerobot_runner.py`` run by ``lerobot_python`` in the same run; where that interpreter is missing they
are skipped with one line that says how to build it (``scripts/setup-lerobot.sh``).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from ilkit.errors import IlkitError
from ilkit.eval.report import table

COLUMNS = ["system", "policy", "chunk", "batch", "steps", "ms_per_decision", "ms_per_step", "params", "flops",
           "flop_bound_ratio"]
ITERATIVE = ("diffusion", "flow")
RUNNER = Path(__file__).with_name("lerobot_runner.py")
SETUP = ("python -m venv .venv-lerobot && .venv-lerobot/bin/pip install torch==2.14.1 torchvision==0.29.1 'lerobot<0.4' "
         "(scripts/setup-lerobot.sh)")


@dataclass
class SpeedTarget:
    """The row the speed targets are about: flow over a hidden x depth backbone."""

    head: str = "flow"
    hidden: int = 512
    depth: int = 3
    chunk: int = 16
    steps: int = 10
    batch: int = 1
    max_ms: float = 1.0
    """PASS when its ms_per_decision is at most this."""


@dataclass
class SpeedConfig:
    """What one ``ilkit bench speed`` run measures."""

    heads: list[str] = field(default_factory=lambda: ["mse", "gaussian", "mdn", "categorical", "ar", "diffusion", "flow"])
    """Heads to time (names in ``ilkit.policies.registry.HEADS``)."""
    chunks: list[int] = field(default_factory=lambda: [1, 8, 16])
    batches: list[int] = field(default_factory=lambda: [1, 64])
    steps: list[int] = field(default_factory=lambda: [1, 2, 4, 10])
    """Sampler steps for diffusion and flow."""
    obs_dim: int = 39
    action_dim: int = 4
    choices: int = 3
    """Discrete actions for categorical."""
    hidden: int = 256
    depth: int = 3
    executed: int | None = None
    """Steps executed per chunk for ms_per_step (at most the chunk); None: the whole chunk (open loop)."""
    threads: int = 2
    """torch intra-op threads, for ilkit and LeRobot alike."""
    repeats: int = 30
    """Timed calls per row (after one warm-up); fewer where a row passes ``row_seconds``, never under 3."""
    row_seconds: float = 2.0
    matmul_size: int = 1024
    """The FLOP bound: GFLOP/s of a float32 (n x n) @ (n x n) matmul, median of ``repeats`` // 3 + 1."""
    target: SpeedTarget = field(default_factory=SpeedTarget)
    ar_max_ms: float = 10.0
    """PASS when ar at the largest chunk, batch 1, decides in at most this."""
    lerobot: bool = True
    """Time LeRobot's diffusion (DDIM ``lerobot_ddim_steps`` and DDPM) and ACT in its own environment."""
    lerobot_python: str = ".venv-lerobot/bin/python"
    lerobot_ddim_steps: int = 10
    lerobot_repeats: int = 5
    seed: int = 0

    def __post_init__(self) -> None:
        from ilkit.policies.registry import HEADS

        if isinstance(self.target, dict):
            self.target = SpeedTarget(**self.target)
        bad = [h for h in self.heads if h not in HEADS]
        if bad or not self.heads:
            raise IlkitError(f"bench speed: head {bad[0] if bad else '(none)'!r} is not one of {', '.join(HEADS)}")
        for name in ("chunks", "batches", "steps"):
            values = getattr(self, name)
            if not values or min(values) < 1:
                raise IlkitError(f"bench speed: {name} must be a non-empty list of integers >= 1, got {values}")
        if min(self.obs_dim, self.action_dim, self.hidden, self.threads, self.repeats, self.matmul_size) < 1 or self.choices < 2:
            raise IlkitError("bench speed: obs_dim, action_dim, hidden, threads, repeats, matmul_size must be >= 1 and choices >= 2")
        if self.executed is not None and self.executed < 1:
            raise IlkitError(f"bench speed: executed must be >= 1 or null, got {self.executed}")


# ---- measuring ---------------------------------------------------------------------------------------------
def median_seconds(fn: Callable[[], Any], repeats: int, budget_s: float) -> float:
    """Median wall seconds of fn() over ``repeats`` calls after one warm-up (stops early past ``budget_s``, after 3)."""
    fn()
    times: list[float] = []
    start = time.perf_counter()
    while len(times) < repeats and (len(times) < 3 or time.perf_counter() - start < budget_s):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def decision_seconds(policy: Any, obs: Any, repeats: int, budget_s: float) -> float:
    """Median wall seconds of one ``policy.predict_action_chunk(obs)`` (``median_seconds``): timed, never acted on."""
    with torch.no_grad():
        return median_seconds(lambda: policy.predict_action_chunk(obs), repeats, budget_s)


def matmul_gflops(n: int, repeats: int) -> float:
    """This machine's float32 matmul GFLOP/s: 2 n^3 FLOPs per (n x n) @ (n x n), median over ``repeats``."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    out = torch.empty(n, n)
    seconds = median_seconds(lambda: torch.mm(a, b, out=out), repeats, budget_s=10.0)
    return 2 * n**3 / seconds / 1e9


def count_flops(fn: Callable[[], Any]) -> int:
    """FLOPs of one fn() as ``torch.utils.flop_counter`` counts them (matmuls and attention), on the torch
    path: the counter does not see the numpy one (``ilkit.policies.fastpath``), which computes the same."""
    from torch.utils.flop_counter import FlopCounterMode

    from ilkit.policies import fastpath

    with fastpath.disabled(), FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


def make_policy(cfg: SpeedConfig, head: str, chunk: int, hidden: int, depth: int) -> Any:
    """An untrained policy in eval mode for a (obs_dim,) observation and unit normalization."""
    from ilkit.data.normalizer import Normalizer
    from ilkit.data.schema import ACTION, OBS
    from ilkit.policies import HEADS, PolicyConfig, build_policy

    discrete = HEADS[head].discrete
    action_dim = 1 if discrete else cfg.action_dim
    config = PolicyConfig(head=head, chunk=chunk, hidden=hidden, depth=depth, obs_shape=(cfg.obs_dim,), action_dim=action_dim,
                          action_choices=cfg.choices if discrete else None)
    norm = Normalizer({OBS: ("mean_std", np.zeros(cfg.obs_dim), np.ones(cfg.obs_dim)),
                       ACTION: ("identity" if discrete else "min_max", np.zeros(action_dim), np.ones(action_dim))})
    return build_policy(config, norm).eval()


def time_policy(cfg: SpeedConfig, policy: Any, batch: int, steps: int | None, gflops: float, policy_name: str) -> dict[str, Any]:
    """One ilkit row (``COLUMNS``)."""
    if steps is not None:
        policy.set_inference(steps=steps)
    chunk = policy.config.chunk
    obs = torch.randn(batch, policy.config.n_obs, cfg.obs_dim, generator=torch.Generator().manual_seed(cfg.seed))
    seconds = decision_seconds(policy, obs, cfg.repeats, cfg.row_seconds)
    flops = count_flops(lambda: policy.predict_action_chunk(obs))
    return row("ilkit", policy_name, chunk, batch, steps, seconds * 1e3, min(cfg.executed or chunk, chunk), policy.num_params(),
               flops, gflops)


def row(system: str, policy: str, chunk: int, batch: int, steps: int | None, ms: float, executed: int, params: int,
        flops: int, gflops: float) -> dict[str, Any]:
    bound_ms = flops / (gflops * 1e9) * 1e3
    return {"system": system, "policy": policy, "chunk": chunk, "batch": batch, "steps": steps, "ms_per_decision": float(f"{ms:.4g}"),
            "ms_per_step": float(f"{ms / executed:.4g}"), "params": params, "flops": flops,
            "flop_bound_ratio": float(f"{ms / bound_ms:.3g}") if bound_ms > 0 else None}


def lerobot_rows(cfg: SpeedConfig, gflops: float) -> tuple[list[dict[str, Any]], str | None]:
    """LeRobot's rows from its own interpreter, or ([], why they are skipped)."""
    python = Path(cfg.lerobot_python)
    if not cfg.lerobot:
        return [], "LeRobot rows skipped: lerobot is false in the config"
    if not python.exists():
        return [], f"LeRobot rows skipped: no interpreter at {cfg.lerobot_python} (build it: {SETUP})"
    opts = {"batches": [1], "repeats": cfg.lerobot_repeats, "threads": cfg.threads, "ddim_steps": cfg.lerobot_ddim_steps}
    proc = subprocess.run([str(python), str(RUNNER), json.dumps(opts)], capture_output=True, text=True)
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        return [], f"LeRobot rows skipped: {RUNNER.name} failed under {cfg.lerobot_python}: {last}"
    rows = []
    for line in proc.stdout.splitlines():
        if line.startswith("{"):
            r = json.loads(line)
            executed = max(1, round(r["ms_per_decision"] / r["ms_per_step"]))
            rows.append(row("lerobot", r["policy"], r["chunk"], r["batch"], r["steps"], r["ms_per_decision"], executed,
                            r["params"], r["flops"], gflops))
    return rows, None


# ---- the bench ---------------------------------------------------------------------------------------------
def run_speed(cfg: SpeedConfig, log: Callable[[str], None] | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Every (head, chunk, batch[, steps]) row, the target row and LeRobot's rows; and the summary (GFLOP/s,
    target lines, skip message)."""
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    gflops = matmul_gflops(cfg.matmul_size, cfg.repeats // 3 + 1)
    if log:
        log(f"matmul {cfg.matmul_size}x{cfg.matmul_size}: {gflops:.1f} GFLOP/s on {cfg.threads} threads")
    rows = []
    for head in cfg.heads:
        for chunk in cfg.chunks:
            policy = make_policy(cfg, head, chunk, cfg.hidden, cfg.depth)
            for batch in cfg.batches:
                for steps in (cfg.steps if head in ITERATIVE else [None]):
                    rows.append(time_policy(cfg, policy, batch, steps, gflops, head))
                    if log:
                        log(f"{head} chunk {chunk} batch {batch} steps {steps}: {rows[-1]['ms_per_decision']:.3f} ms")
    t = cfg.target
    target_name = f"{t.head} ({t.depth}x{t.hidden})"
    rows.append(time_policy(cfg, make_policy(cfg, t.head, t.chunk, t.hidden, t.depth), t.batch, t.steps, gflops, target_name))
    lerobot, skipped = lerobot_rows(cfg, gflops)
    rows += lerobot
    summary = {"gflops": float(f"{gflops:.3g}"), "threads": cfg.threads, "lerobot_skipped": skipped,
               "targets": targets(cfg, rows, target_name)}
    return rows, summary


def targets(cfg: SpeedConfig, rows: list[dict[str, Any]], target_name: str) -> list[dict[str, Any]]:
    """The issue's speed targets as {name, status: PASS | FAIL | SKIP, detail}."""
    t = cfg.target
    flow = next(r for r in rows if r["system"] == "ilkit" and r["policy"] == target_name)
    ms = flow["ms_per_decision"]
    out = [{"name": f"{target_name} k={t.chunk} {t.steps} steps batch {t.batch} <= {t.max_ms:g} ms",
            "status": "PASS" if ms <= t.max_ms else "FAIL", "detail": f"{ms:.3f} ms"}]
    ar = [r for r in rows if r["system"] == "ilkit" and r["policy"] == "ar" and r["batch"] == 1 and r["chunk"] == max(cfg.chunks)]
    if ar:
        out.append({"name": f"ar chunk {max(cfg.chunks)} action_dim {cfg.action_dim} batch 1 <= {cfg.ar_max_ms:g} ms",
                    "status": "PASS" if ar[0]["ms_per_decision"] <= cfg.ar_max_ms else "FAIL",
                    "detail": f"{ar[0]['ms_per_decision']:.3f} ms"})
    lr = {r["policy"]: r for r in rows if r["system"] == "lerobot" and r["batch"] == t.batch}
    for name, need, policy in ((f"1000x faster than LeRobot diffusion DDIM {cfg.lerobot_ddim_steps}", 1000.0, "diffusion (ddim)"),
                               ("faster than LeRobot ACT", 1.0, "act")):
        if policy not in lr:
            out.append({"name": name, "status": "SKIP", "detail": "no LeRobot rows"})
            continue
        speedup = lr[policy]["ms_per_decision"] / ms
        out.append({"name": name, "status": "PASS" if speedup >= need else "FAIL", "detail": f"{speedup:.0f}x"})
    return out


def render_text(rows: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    lines = [f"bench speed: matmul {summary['gflops']} GFLOP/s on {summary['threads']} threads "
             "(flop_bound_ratio = ms_per_decision / the FLOP-bound time)", table(rows, COLUMNS)]
    if summary["lerobot_skipped"]:
        lines.append(summary["lerobot_skipped"])
    lines += [f"{t['status']} {t['name']} ({t['detail']})" for t in summary["targets"]]
    return "\n".join(lines)

"""``ilkit bench chunking``: chunk length x executor, with and without mid-episode perturbations.

For every env: collect expert demos once (unperturbed), train one policy per chunk length k, then
evaluate each policy under every executor, on the same seeded episodes, at each perturbation level,
given to envs that take the ``disturbance`` option (default ``gust``; fork: a lateral push that lands
after the car has committed to a side, mid-chunk, so it separates an executor that replans from one
that is blind to it; ``perturb`` is fork's early push or moved obstacle, before the decision).
Rows report success, policy queries per episode, policy compute per env step (ms, queries batched over
the envs stepped together) and smoothness = mean |a_t - a_{t-1}| within episodes.

Executors written with ``k/2`` (``receding:k/2``, ``blend:k/2``) resolve per chunk length.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ilkit.errors import IlkitError

DEFAULT_POLICY = "mdn"  # the cheapest expressive head per decision (docs/results.md, bench multimodal)
DEFAULT_CHUNKS = (1, 4, 8, 16)
DEFAULT_EXECUTORS = ("open-loop", "receding:1", "receding:k/2", "temporal:0.01", "blend:k/2")
DEFAULT_PERTURB = (0.0, 1.0)  # every perturbed episode is perturbed: the effect is not halved by clean ones
DEFAULT_DISTURBANCE = "gust"
OPTIONAL_ENVS = ("metaworld/reach-v3",)  # included by default only where the name resolves
COLUMNS = ["env", "perturb", "chunk", "executor", "success_rate", "queries_per_episode", "ms_per_step", "smoothness"]


@dataclass
class ChunkingConfig:
    """What ``ilkit bench chunking`` runs; every field is a CLI option."""

    envs: tuple[str, ...] = ()
    """ENV names; empty = fork plus each of OPTIONAL_ENVS that resolves (with a scripted expert)."""
    perturb: tuple[float, ...] = DEFAULT_PERTURB
    """Perturbation probabilities, given as the ``disturbance`` env option to envs that take it (others run at 0)."""
    disturbance: str = DEFAULT_DISTURBANCE
    """The env option the ``perturb`` levels set: ``gust`` (fork: a push after the decision, mid-chunk) or ``perturb``
    (fork: an early push or moved obstacle, before the decision)."""
    chunks: tuple[int, ...] = DEFAULT_CHUNKS
    """Chunk lengths k; one policy is trained per (env, k)."""
    executors: tuple[str, ...] = DEFAULT_EXECUTORS
    """Executor specs; ``k/2`` resolves per chunk length."""
    policy: str = DEFAULT_POLICY
    """Head name in the registry."""
    demos: int = 100
    """Expert demos per env."""
    steps: int = 2000
    """Training steps per policy."""
    hidden: int = 128
    """Backbone width (smaller than ``ilkit train``'s 256 so that 4+ policies train in minutes)."""
    depth: int = 2
    """Backbone residual blocks."""
    episodes: int = 100
    """Evaluation episodes per (env, perturb, k, executor)."""
    num_envs: int = 16
    """Envs stepped together (policy queries are batched over them)."""
    seed: int = 0
    """Seeds demos, training and evaluation."""
    out: Path = Path("runs/bench-chunking")
    """Where datasets, runs and the figure go."""

    def __post_init__(self) -> None:
        from ilkit.execute.executors import make_executor
        from ilkit.policies.registry import HEADS

        if self.policy not in HEADS:
            raise IlkitError(f"--policy {self.policy!r} is not a head: use one of {', '.join(HEADS)}")
        for name, v in (("demos", self.demos), ("steps", self.steps), ("episodes", self.episodes), ("num-envs", self.num_envs)):
            if v < 1:
                raise IlkitError(f"--{name} must be >= 1, got {v}")
        if not self.chunks or any(k < 1 for k in self.chunks):
            raise IlkitError(f"--chunks must be integers >= 1, got {list(self.chunks)}")
        if not self.disturbance.isidentifier():
            raise IlkitError(f"disturbance {self.disturbance!r} is not an env option name: use gust or perturb")
        if not self.perturb:
            raise IlkitError("perturb: give at least one level, e.g. [0, 1]")
        if any(not 0.0 <= p <= 1.0 for p in self.perturb):
            raise IlkitError(f"--perturb values are probabilities in [0, 1], got {list(self.perturb)}")
        for spec in self.executors:
            for k in self.chunks:
                make_executor(spec, k)  # validate every (spec, k) before spending minutes training
        from ilkit.algos.bc import check_settings

        for k in self.chunks:
            check_settings(self.policy, chunk=k, hidden=self.hidden, depth=self.depth)


def default_envs() -> tuple[str, ...]:
    """fork, plus each optional env whose name resolves to an env with a scripted expert."""
    from ilkit.envs.registry import env_spec

    names = ["fork"]
    for name in OPTIONAL_ENVS:
        try:
            if env_spec(name).expert is not None:
                names.append(name)
        except IlkitError:
            pass  # adapter not installed / not merged yet
    return tuple(names)


def perturb_levels(env: str, levels: Sequence[float], disturbance: str = DEFAULT_DISTURBANCE) -> list[float]:
    """The requested levels if ``env`` takes the ``disturbance`` option, else only 0."""
    from ilkit.envs.registry import make_env

    nonzero = [p for p in levels if p > 0]
    if nonzero:
        try:
            make_env(env, **{disturbance: nonzero[0]}).close()
        except (IlkitError, TypeError, ValueError):
            return [0.0]
    return sorted(set(levels))


def smoothness(actions: Sequence[np.ndarray]) -> float:
    """Mean |a_t - a_{t-1}| over consecutive steps within episodes (and action dimensions)."""
    diffs = [np.abs(np.diff(np.asarray(a, np.float64), axis=0)).mean(-1) for a in actions if len(a) > 1]
    return float(np.concatenate(diffs).mean()) if diffs else 0.0


def _demos(cfg: ChunkingConfig, env: str, log: Callable[[str], None]):
    from ilkit.collect import ensure_demos

    root = cfg.out / f"{env.replace('/', '_')}-demos"
    log(f"demos of {env} in {root}")
    return ensure_demos(env, root, cfg.demos, seed=cfg.seed)


def run_chunking(cfg: ChunkingConfig, log: Callable[[str], None] = lambda s: None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Runs the benchmark; returns its rows and a summary (training times, brittleness check, figure)."""
    from ilkit.algos import TrainConfig, train_on_dataset
    from ilkit.eval import evaluate_policy

    envs = cfg.envs or default_envs()
    rows: list[dict[str, Any]] = []
    train_seconds: dict[str, float] = {}
    start = time.perf_counter()
    eval_seed = 10_000 + cfg.seed
    for env in envs:
        levels = perturb_levels(env, cfg.perturb, cfg.disturbance)
        ds = _demos(cfg, env, log)
        for k in cfg.chunks:
            tc = TrainConfig(steps=cfg.steps, seed=cfg.seed, progress=False)
            # exactly the first ``demos`` episodes, even if an earlier run left a bigger dataset in ``out``
            policy, res = train_on_dataset(ds, cfg.policy, tc, cfg.out / f"{env.replace('/', '_')}-{cfg.policy}-k{k}",
                                           episodes=list(range(cfg.demos)), chunk=k, hidden=cfg.hidden, depth=cfg.depth)
            train_seconds[f"{env} k={k}"] = res.seconds
            log(f"{env}: trained {cfg.policy} k={k} in {res.seconds:.0f}s")
            for p in levels:
                for spec in cfg.executors:
                    report, results = evaluate_policy(policy, env, cfg.episodes, seed=eval_seed, execute=spec,
                                                      num_envs=cfg.num_envs, env_kwargs={cfg.disturbance: p} if p > 0 else {})
                    rows.append({
                        "env": env, "perturb": p, "chunk": k, "executor": spec,
                        "success_rate": report.success_rate, "queries_per_episode": report.queries_per_episode,
                        "ms_per_step": report.ms_per_step, "smoothness": smoothness([r.actions for r in results]),
                    })
                    log(f"  perturb={p} {spec:>13}: success {report.success_rate:.2f}")
    figure = save_chunking_figure(rows, cfg.out / "chunking.png", cfg.disturbance)
    summary = {"train_seconds": train_seconds, "checks": brittleness_checks(rows), "figure": str(figure),
               "wall_seconds": time.perf_counter() - start, "policy": cfg.policy, "disturbance": cfg.disturbance}
    return rows, summary


def brittleness_checks(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per perturbed env and k > 1: does open loop lose more success to the perturbation than receding does?

    ``drop`` = success without perturbation - success with it, on the same seeds. The check passes when
    open loop's drop exceeds the smaller of receding:1's and receding:k/2's (replanning recovers better).
    """
    def success(env: str, p: float, k: int, spec: str) -> float | None:
        hit = [r["success_rate"] for r in rows if (r["env"], r["perturb"], r["chunk"], r["executor"]) == (env, p, k, spec)]
        return hit[0] if hit else None

    checks = []
    for env, p, k in sorted({(r["env"], r["perturb"], r["chunk"]) for r in rows if r["perturb"] > 0 and r["chunk"] > 1}):
        drops = {}
        for spec in ("open-loop", "receding:1", "receding:k/2"):
            clean, hit = success(env, 0.0, k, spec), success(env, p, k, spec)
            if clean is not None and hit is not None:
                drops[spec] = round(clean - hit, 6)  # success rates are multiples of 1/episodes: no float ties
        if "open-loop" not in drops or len(drops) < 2:
            continue
        best_receding = min(v for s, v in drops.items() if s != "open-loop")
        checks.append({"env": env, "perturb": p, "chunk": k, "drops": drops, "pass": bool(drops["open-loop"] > best_receding)})
    return checks


def save_chunking_figure(rows: list[dict[str, Any]], path: Path, disturbance: str = DEFAULT_DISTURBANCE) -> Path:
    """Success vs chunk length, one line per executor, one panel per (env, perturbation level)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = sorted({(r["env"], r["perturb"]) for r in rows})
    executors = list(dict.fromkeys(r["executor"] for r in rows))
    fig, axes = plt.subplots(1, len(panels), figsize=(3.6 * len(panels), 3.2), squeeze=False, sharey=True)
    for ax, (env, p) in zip(axes[0], panels):
        for spec in executors:
            pts = sorted((r["chunk"], r["success_rate"]) for r in rows if (r["env"], r["perturb"], r["executor"]) == (env, p, spec))
            ax.plot([c for c, _ in pts], [s for _, s in pts], marker="o", lw=1.2, label=spec)
        ax.set_xscale("log", base=2)
        ax.set_xticks(sorted({r["chunk"] for r in rows}), [str(c) for c in sorted({r["chunk"] for r in rows})])
        ax.set_title(f"{env}, {disturbance}={p:g}" if p > 0 else f"{env}, undisturbed", fontsize=9)
        ax.set_xlabel("chunk length k")
        ax.set_ylim(-0.03, 1.03)
    axes[0][0].set_ylabel("success rate")
    axes[0][-1].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def render_text(rows: list[dict[str, Any]], summary: dict[str, Any]) -> str:
    """The table, the brittleness checks as pass/fail lines, and where the figure is."""
    from ilkit.eval.report import table

    lines = [table(rows, COLUMNS), ""]
    for c in summary["checks"]:
        drops = ", ".join(f"{s} {d:+.2f}" for s, d in c["drops"].items())
        lines.append(f"{'PASS' if c['pass'] else 'FAIL'}  open-loop brittleness, {c['env']} k={c['chunk']} "
                     f"perturb={c['perturb']:g}: success drop {drops} (open loop should drop more than receding)")
    lines.append(f"policy {summary['policy']}; perturb levels set env option {summary['disturbance']}; figure: {summary['figure']}; {summary['wall_seconds']:.0f}s in all")
    return "\n".join(lines)

"""``ilkit bench compounding``: total tracking cost vs horizon T for BC and DAgger on ``track``.

For each horizon T, BC trains on ``episodes`` expert episodes of length T; DAgger starts from
``init_demos`` of them and adds ``rounds`` x ``per_round`` learner rollouts relabelled by the expert,
so both use exactly ``episodes * T`` expert labels. Cost = sum over the episode of the squared lateral
error, averaged over the evaluation episodes. A straight-line fit of log cost on log T gives the
exponents: theory says about 2 for BC (errors add up unchecked) and about 1 for DAgger.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ilkit.algos.bc import TrainConfig, train_on_dataset
from ilkit.algos.dagger import DaggerConfig, DaggerRun
from ilkit.collect.recorder import collect
from ilkit.data.dataset import Dataset
from ilkit.eval.evaluate import evaluate_policy
from ilkit.errors import IlkitError

TARGET_BC, TARGET_DAGGER = 1.6, 1.3


@dataclass
class CompoundingConfig:
    """Sizes of the sweep (defaults are what docs/BENCHMARKS.md reports)."""

    horizons: Sequence[int] = (25, 50, 100, 200, 400)
    episodes: int = 16
    """Expert episodes worth of labels for each method (BC: all demos; DAgger: demos + rollouts)."""
    init_demos: int = 4
    rounds: int = 3
    per_round: int = 4
    steps: int = 1000
    hidden: int = 64
    depth: int = 2
    beta: str = "exponential:0.5"
    """DAgger's mixture schedule (Ross et al.'s beta_i = p^i)."""
    eval_episodes: int = 16
    seeds: int = 2
    """Independent repeats (demo seeds and network initialisations); costs are averaged over them."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.init_demos + self.rounds * self.per_round != self.episodes:
            raise IlkitError(f"compounding: init_demos + rounds * per_round must equal episodes ({self.episodes}) to match labels")
        if len(self.horizons) < 2:
            raise IlkitError("compounding: need at least two horizons to fit an exponent")


def fit_exponent(horizons: Sequence[float], costs: Sequence[float]) -> float:
    """Slope of log(cost) against log(T) by least squares."""
    x, y = np.log(np.asarray(horizons, float)), np.log(np.maximum(np.asarray(costs, float), 1e-12))
    return float(np.polyfit(x, y, 1)[0])


def _cost(policy: Any, T: int, cfg: CompoundingConfig) -> float:
    rep, results = evaluate_policy(policy, "track", cfg.eval_episodes, seed=50_000, env_kwargs={"horizon": T})
    return float(np.mean([-r.total_return for r in results]))


def _one(T: int, seed: int, cfg: CompoundingConfig, root: Path) -> tuple[float, int, float, int]:
    """BC and DAgger costs (and labels) at horizon T for one repeat."""
    kw = {"horizon": int(T)}
    tcfg = TrainConfig(steps=cfg.steps, batch_size=256, seed=seed, progress=False)
    data = root / f"demos_T{T}_s{seed}"
    if not (data / "meta" / "info.json").is_file():
        collect("track", data, cfg.episodes, seed=seed * 1000, env_kwargs=kw, keep="all")
    ds = Dataset(data)
    bc, _ = train_on_dataset(ds, "mse", tcfg, None, hidden=cfg.hidden, depth=cfg.depth)
    dcfg = DaggerConfig(env="track", data=str(data), rounds=cfg.rounds, episodes_per_round=cfg.per_round, beta=cfg.beta,
                        steps=cfg.steps, hidden=cfg.hidden, depth=cfg.depth, eval_episodes=2, seed=seed, env_kwargs=kw)
    # DAgger's demos are the first init_demos of the same dataset: a sub-dataset keeps the label count exact.
    init = root / f"init_T{T}_s{seed}"
    if not (init / "meta" / "info.json").is_file():
        collect("track", init, cfg.init_demos, seed=seed * 1000, env_kwargs=kw, keep="all")
    dcfg.data = str(init)
    run = DaggerRun(dcfg, root / f"dagger_T{T}_s{seed}")
    last = run.run()[-1]
    from ilkit.policies.checkpoint import load_policy

    return _cost(bc, T, cfg), ds.num_steps, _cost(load_policy(run.root), T, cfg), int(last["expert_labels"])


def run_compounding(cfg: CompoundingConfig, workdir: str | Path | None = None) -> dict[str, Any]:
    """Runs the sweep; returns {"rows": [...], "exponents": {...}, "pass": {...}}."""
    tmp = tempfile.TemporaryDirectory() if workdir is None else None
    root = Path(tmp.name if tmp else workdir)
    rows: list[dict[str, Any]] = []
    for T in cfg.horizons:
        runs = [_one(int(T), cfg.seed + k, cfg, root) for k in range(cfg.seeds)]
        rows.append({"method": "bc", "horizon": int(T), "cost": float(np.mean([r[0] for r in runs])), "expert_labels": runs[0][1],
                     "cost_per_seed": [r[0] for r in runs]})
        rows.append({"method": "dagger", "horizon": int(T), "cost": float(np.mean([r[2] for r in runs])), "expert_labels": runs[0][3],
                     "cost_per_seed": [r[2] for r in runs]})
    exps = {m: fit_exponent([r["horizon"] for r in rows if r["method"] == m], [r["cost"] for r in rows if r["method"] == m])
            for m in ("bc", "dagger")}
    passed = {"bc": exps["bc"] >= TARGET_BC, "dagger": exps["dagger"] <= TARGET_DAGGER}
    if tmp is not None:
        tmp.cleanup()
    return {"rows": rows, "exponents": exps, "targets": {"bc_min": TARGET_BC, "dagger_max": TARGET_DAGGER}, "pass": passed}


def save_plot(result: dict[str, Any], path: str | Path) -> Path:
    """Log-log plot of cost vs horizon, one line per method, with the fitted exponent in the legend."""
    import matplotlib.pyplot as plt

    from ilkit.eval.plots import save_figure  # selects the Agg backend

    fig, ax = plt.subplots(figsize=(4.5, 3.4))
    for m, style in (("bc", "o-"), ("dagger", "s-")):
        pts = [(r["horizon"], r["cost"]) for r in result["rows"] if r["method"] == m]
        ax.loglog(*zip(*pts), style, label=f"{m} (slope {result['exponents'][m]:.2f})")
    ax.set_xlabel("horizon T")
    ax.set_ylabel("total cost (sum of squared lateral error)")
    ax.legend(fontsize=8)
    return save_figure(fig, path, dpi=110)

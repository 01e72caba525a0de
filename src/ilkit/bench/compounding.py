"""``ilkit bench compounding``: total tracking cost vs horizon T for BC and DAgger on ``track``.

For each horizon T, BC trains on ``episodes`` expert episodes of length T; DAgger starts from
``init_demos`` of them and adds ``rounds`` x ``per_round`` learner rollouts relabelled by the expert,
so both use exactly ``episodes * T`` expert labels. The per-step error is controlled: the expert
demonstrates on a calm road (``noise=0``), and every learner drives (in DAgger's rollouts and in
evaluation) with actuation noise ``noise`` (Track-v0's option), so BC and DAgger make the same
per-step error and differ only in how they react to it. Cost = sum over the episode of the squared
lateral error, averaged over the evaluation episodes. Repeats (``seeds``: demos and network
initialisations) are combined by the geometric mean, the average in log space where the exponent is
fitted, so one runaway repeat does not set the slope alone; a straight-line fit of log cost on log T
over every repeat gives the exponents: theory says about 2 for BC (errors add up unchecked) and about
1 for DAgger.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ilkit.algos.bc import TrainConfig, train_on_dataset
from ilkit.algos.dagger import DaggerConfig, DaggerRun
from ilkit.policies.config import PolicySpec
from ilkit.collect.recorder import collect
from ilkit.data.dataset import Dataset
from ilkit.eval.evaluate import evaluate_policy
from ilkit.errors import IlkitError

TARGET_BC, TARGET_DAGGER = 1.6, 1.3


@dataclass
class CompoundingConfig:
    """Sizes of the sweep (``configs/bench/compounding.yaml`` holds the published figure's)."""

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
    noise: float = 0.3
    """The learners' actuation noise (std of a per-step Gaussian on the action); 0 leaves only fit error."""
    seeds: int = 4
    """Independent repeats (demo seeds and network initialisations), combined by the geometric mean."""
    seed: int = 0

    def __post_init__(self) -> None:
        if self.init_demos + self.rounds * self.per_round != self.episodes:
            raise IlkitError(f"compounding: init_demos + rounds * per_round must equal episodes ({self.episodes}) to match labels")
        if len(self.horizons) < 2:
            raise IlkitError("compounding: need at least two horizons to fit an exponent")


def fit_exponent(horizons: Sequence[float], costs: Sequence[float]) -> float:
    """Slope of log(cost) against log(T) by least squares (pass repeated horizons for several repeats)."""
    x, y = np.log(np.asarray(horizons, float)), np.log(np.maximum(np.asarray(costs, float), 1e-12))
    return float(np.polyfit(x, y, 1)[0])


def geometric_mean(values: Sequence[float]) -> float:
    """exp(mean(log v)): the per-horizon cost whose log is the mean of the repeats' logs."""
    return float(np.exp(np.mean(np.log(np.maximum(np.asarray(values, float), 1e-12)))))


def _cost(policy: Any, T: int, cfg: CompoundingConfig) -> float:
    kw = {"horizon": T, "noise": cfg.noise}
    rep, results = evaluate_policy(policy, "track", cfg.eval_episodes, seed=50_000, env_kwargs=kw)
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
    dcfg = DaggerConfig(env="track", data=str(data), rounds=cfg.rounds, per_round=cfg.per_round, beta=cfg.beta,
                        eval_episodes=2, seed=seed, env_kwargs={**kw, "noise": cfg.noise},  # the learner rolls out with its per-step error
                        policy=PolicySpec(hidden=cfg.hidden, depth=cfg.depth), train=TrainConfig(steps=cfg.steps, progress=False))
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
        for method, i in (("bc", 0), ("dagger", 2)):
            per_seed = [r[i] for r in runs]
            rows.append({"method": method, "horizon": int(T), "cost": geometric_mean(per_seed), "expert_labels": runs[0][i + 1],
                         "cost_per_seed": per_seed})
    exps, per_seed_exps = {}, {}
    for m in ("bc", "dagger"):
        mine = [r for r in rows if r["method"] == m]
        exps[m] = fit_exponent([r["horizon"] for r in mine for _ in r["cost_per_seed"]], [c for r in mine for c in r["cost_per_seed"]])
        per_seed_exps[m] = [fit_exponent([r["horizon"] for r in mine], [r["cost_per_seed"][k] for r in mine]) for k in range(cfg.seeds)]
    passed = {"bc": exps["bc"] >= TARGET_BC, "dagger": exps["dagger"] <= TARGET_DAGGER}
    if tmp is not None:
        tmp.cleanup()
    return {"rows": rows, "exponents": exps, "exponents_per_seed": per_seed_exps, "noise": cfg.noise,
            "targets": {"bc_min": TARGET_BC, "dagger_max": TARGET_DAGGER}, "pass": passed}


def save_plot(result: dict[str, Any], path: str | Path) -> Path:
    """Log-log plot of cost vs horizon: each repeat faint, the geometric mean joined, fitted exponents in the legend."""
    import matplotlib.pyplot as plt

    from ilkit.eval.plots import save_figure  # selects the Agg backend

    fig, ax = plt.subplots(figsize=(4.8, 3.6))
    for m, style, colour in (("bc", "o-", "C0"), ("dagger", "s-", "C1")):
        rows = [r for r in result["rows"] if r["method"] == m]
        for r in rows:
            ax.scatter([r["horizon"]] * len(r["cost_per_seed"]), r["cost_per_seed"], s=8, color=colour, alpha=0.35, lw=0)
        ax.loglog([r["horizon"] for r in rows], [r["cost"] for r in rows], style, color=colour,
                  label=f"{m} (slope {result['exponents'][m]:.2f})")
    horizons = sorted({r["horizon"] for r in result["rows"]})
    ax.set_xticks(horizons, [str(h) for h in horizons])
    ax.xaxis.set_minor_locator(plt.NullLocator())
    ax.set_xlabel("horizon T")
    ax.set_ylabel("total cost (sum of squared lateral error)")
    ax.set_title(f"Track-v0, learner noise {result.get('noise', 0):g}", fontsize=9)
    ax.legend(fontsize=8)
    return save_figure(fig, path, dpi=110)

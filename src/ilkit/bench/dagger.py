"""``ilkit bench dagger``: success and return vs expert labels for BC, DAgger and HG-DAgger.

Per env: the expert on the evaluation seeds; BC trained on more and more demonstrations; DAgger
(by default beta = 0 after round 0) and HG-DAgger (auto gate) from a few demonstrations, each with
the ``uniform`` and ``balanced:0.5`` samplers, one row per round. Every row counts the expert labels
the policy was trained on (demonstration steps + correction steps).

Target: DAgger and HG-DAgger reach >= 95% of the expert's success (return where the env has no
success signal) with at most half the labels BC needs. When BC never reaches it, BC needs more than
its largest budget L, and a method passes only if it gets there within L / 2 (a conservative test).
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from ilkit.algos.bc import TrainConfig, train_on_dataset
from ilkit.algos.dagger import DaggerConfig, DaggerRun, beta_schedule
from ilkit.bench.suite import check_metaworld_obs, metaworld_view
from ilkit.collect.recorder import collect
from ilkit.data.dataset import Dataset
from ilkit.envs.registry import env_spec, make_env
from ilkit.errors import IlkitError
from ilkit.eval.evaluate import evaluate_expert, evaluate_policy

SAMPLERS = ("uniform", "balanced:0.5")
METHODS = {"dagger": "none", "hg-dagger": "auto"}  # method -> gate
FRACTION = 0.95


@dataclass
class BenchConfig:
    """Budgets of one bench run (the defaults are what docs/BENCHMARKS.md reports)."""

    policy: str = "mse"
    bc_demos: Sequence[int] = (5, 10, 20, 40, 80)
    init_demos: int = 5
    rounds: int = 4
    per_round: int = 5
    steps: int = 1500
    hidden: int = 128
    depth: int = 2
    eval_episodes: int = 40
    tau: float = 0.3
    rollout_steps: int | None = None
    """Cap on each DAgger / HG-DAgger learner rollout (None: the env's limit)."""
    beta: str = "constant:0"
    """Plain DAgger's beta schedule (``ilkit dagger --beta``); HG-DAgger's gate decides instead."""
    methods: Sequence[str] = ("dagger", "hg-dagger")
    """Which interactive methods to run (BC always runs: the verdicts compare against it)."""
    seed: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Options passed to every env (e.g. a short ``horizon`` for track in tests)."""
    metaworld_obs: str = "full"
    """What Meta-World policies read: ``full`` or ``relative`` (as in ``ilkit bench suite``)."""

    def __post_init__(self) -> None:
        counts = {"--init-demos": self.init_demos, "--per-round": self.per_round, "--steps": self.steps,
                  "--hidden": self.hidden, "--depth": self.depth, "--eval-episodes": self.eval_episodes}
        bad = [f"{k} {v}" for k, v in counts.items() if v < 1]
        bad += [f"--bc-demos {n}" for n in self.bc_demos if n < 1] + ([f"--rounds {self.rounds}"] if self.rounds < 0 else [])
        bad += [f"--tau {self.tau}"] if not self.tau > 0 else []
        bad += [f"--rollout-steps {self.rollout_steps}"] if self.rollout_steps is not None and self.rollout_steps < 1 else []
        beta_schedule(self.beta)
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown or not self.methods:
            raise IlkitError(f"--methods {','.join(self.methods)}: choose from {', '.join(METHODS)}")
        if bad or not self.bc_demos:
            raise IlkitError(f"bench dagger: {', '.join(bad) or '--bc-demos (empty)'}: counts must be >= 1 "
                             "(--rounds >= 0, --tau > 0)")
        check_metaworld_obs(self.metaworld_obs)

    @classmethod
    def quick(cls, seed: int = 0) -> "BenchConfig":
        """A smoke-sized run (seconds), for tests; its numbers mean nothing."""
        return cls(bc_demos=(2, 4), init_demos=2, rounds=1, per_round=1, steps=20, hidden=16, depth=1, eval_episodes=2, seed=seed)


def resolvable(name: str) -> bool:
    """True when ``name`` resolves to an env with a scripted expert that can be built here."""
    try:
        spec = env_spec(name)
        make_env(name).close()
    except Exception:  # noqa: BLE001 - an adapter missing its package is "not available", whatever it raises
        return False
    return spec.expert is not None


def run_env(env: str, cfg: BenchConfig, root: Path) -> list[dict[str, Any]]:
    """All rows for one env."""
    view, obs_dims = metaworld_view(env, cfg.metaworld_obs)
    kw = {**cfg.env_kwargs, **view}
    ex, _ = evaluate_expert(env, cfg.eval_episodes, seed=1000, env_kwargs=kw)
    common = {"env": env, "expert_success_rate": ex.success_rate, "expert_mean_return": ex.mean_return}
    rows: list[dict[str, Any]] = []
    demos = root / "demos"
    collect(env, demos, max(cfg.bc_demos), seed=cfg.seed, env_kwargs=kw)
    ds = Dataset(demos)
    tcfg = TrainConfig(steps=cfg.steps, batch_size=256, seed=cfg.seed, progress=False)
    for n in cfg.bc_demos:
        pol, _ = train_on_dataset(ds, cfg.policy, tcfg, None, episodes=list(range(n)), hidden=cfg.hidden, depth=cfg.depth,
                                  obs_dims=obs_dims)
        rep, _ = evaluate_policy(pol, env, cfg.eval_episodes, seed=1000, env_kwargs=kw)
        rows.append({**common, "method": "bc", "sampler": "uniform", "round": None, "demos": n,
                     "expert_labels": sum(m.length for m in ds.episodes[:n]), "success_rate": rep.success_rate, "mean_return": rep.mean_return})
    init = root / "init"
    collect(env, init, cfg.init_demos, seed=cfg.seed, env_kwargs=kw)
    for method in cfg.methods:
        gate = METHODS[method]
        for sampler in SAMPLERS:
            dcfg = DaggerConfig(env=env, policy=cfg.policy, data=str(init), rounds=cfg.rounds, episodes_per_round=cfg.per_round,
                                beta=cfg.beta, gate=gate, sampler=sampler, steps=cfg.steps, hidden=cfg.hidden, depth=cfg.depth,
                                eval_episodes=cfg.eval_episodes, tau=cfg.tau, rollout_steps=cfg.rollout_steps, seed=cfg.seed,
                                env_kwargs=kw, obs_dims=obs_dims)
            for r in DaggerRun(dcfg, root / f"{method}-{sampler.replace(':', '')}").run():
                rows.append({**common, "method": method, "sampler": sampler, "round": r["round"], "demos": cfg.init_demos,
                             "expert_labels": r["expert_labels"], "success_rate": r["success_rate"], "mean_return": r["mean_return"]})
    return rows


def labels_to_reach(rows: list[dict[str, Any]], use_success: bool) -> int | None:
    """Fewest expert labels at which a curve reaches FRACTION of the expert (None: never)."""
    hits = []
    for r in rows:
        if use_success:
            ok = r["success_rate"] >= FRACTION * r["expert_success_rate"]
        else:  # returns can be negative: "95% of the way" from the worst row to the expert's return
            lo = min(x["mean_return"] for x in rows)
            ok = r["mean_return"] - lo >= FRACTION * (r["expert_mean_return"] - lo)
        if ok:
            hits.append(r["expert_labels"])
    return min(hits) if hits else None


def verdicts(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Pass/fail per (env, method, sampler) against the target."""
    out = []
    for env in dict.fromkeys(r["env"] for r in rows):
        er = [r for r in rows if r["env"] == env]
        use_success = er[0]["expert_success_rate"] > 0
        bc = [r for r in er if r["method"] == "bc"]
        bc_need = labels_to_reach(bc, use_success)
        budget = bc_need if bc_need is not None else max(r["expert_labels"] for r in bc)
        for method in dict.fromkeys(r["method"] for r in er if r["method"] != "bc"):
            for sampler in SAMPLERS:
                curve = [r for r in er if r["method"] == method and r["sampler"] == sampler]
                need = labels_to_reach(curve, use_success)
                ok = need is not None and need <= budget / 2
                bc_txt = f"BC needs {bc_need}" if bc_need is not None else f"BC never reached it within {budget}"
                out.append({"env": env, "method": method, "sampler": sampler, "labels": need, "bc_labels": bc_need, "pass": ok,
                            "line": f"{env} {method} {sampler}: reaches {FRACTION:.0%} of expert {'success' if use_success else 'return'} "
                                    f"with {need if need is not None else 'never'} labels; {bc_txt}: {'PASS' if ok else 'FAIL'}"})
    return out


def run_bench(envs: Sequence[str], cfg: BenchConfig, workdir: str | Path | None = None) -> tuple[list[dict], list[dict], list[str]]:
    """Rows, verdicts, and the env names skipped because they do not resolve here."""
    use = [e for e in envs if resolvable(e)]
    skipped = [e for e in envs if e not in use]
    if not use:
        raise IlkitError(f"bench dagger: none of the envs {', '.join(envs)} is available here")
    tmp = tempfile.TemporaryDirectory() if workdir is None else None
    root = Path(tmp.name if tmp else workdir)
    rows: list[dict[str, Any]] = []
    for env in use:
        rows += run_env(env, cfg, root / env.replace("/", "_"))
    if tmp is not None:
        tmp.cleanup()
    return rows, verdicts(rows), skipped



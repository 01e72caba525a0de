"""``ilkit bench interfaces``: what the way demonstrations are collected does to a policy trained on them.

Per env and interface: record demonstrations from the env's scripted expert passed through the
interface by a synthetic operator (``ilkit.collect.operators``; ``scripted`` is the expert's own actions,
as ``ilkit collect`` records them), through the recorder's own session; train one head on the first N of
them for each N in ``demos``; evaluate it on seeded episodes (seeds 1000..) and the expert on the same
seeds. Columns: ``action_jerk`` is the demos' mean ``||a_t - 2 a_{t-1} + a_{t-2}||`` (how smooth the
recorded commands are), ``latency_steps`` the operator's reaction time in control steps, ``kept`` the
share of recorded attempts that succeeded (failures are discarded, as a person would).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ilkit.algos import TrainConfig, train_on_dataset
from ilkit.algos.bc import check_spec
from ilkit.bench.suite import check_metaworld_obs, metaworld_view
from ilkit.collect.operators import MODE_OF, record_with_operator
from ilkit.collect.recorder import ensure_demos
from ilkit.data.dataset import Dataset
from ilkit.envs.registry import env_spec
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_expert, evaluate_policy
from ilkit.eval.report import table
from ilkit.policies.config import PolicySpec

INTERFACES = ("scripted", *MODE_OF)
COLUMNS = ["env", "interface", "demos", "policy", "success_rate", "mean_return", "action_jerk", "latency_steps", "kept"]


def _train() -> TrainConfig:
    return TrainConfig(steps=2000, progress=False)


@dataclass
class InterfacesConfig:
    """What one ``ilkit bench interfaces`` run does."""

    envs: list[str] = field(default_factory=lambda: ["fork", "metaworld/push-v3"])
    """ENV names (each needs a scripted expert and a teleop mapping)."""
    interfaces: list[str] = field(default_factory=lambda: list(INTERFACES))
    """scripted, keyboard, gamepad, mouse, kinesthetic, puppet."""
    demos: list[int] = field(default_factory=lambda: [10, 50])
    """Demonstration counts trained on (the first N recorded)."""
    policy: PolicySpec = field(default_factory=lambda: PolicySpec(head="mdn", hidden=256, depth=3))
    """The one head trained on every row."""
    train: TrainConfig = field(default_factory=_train)
    metaworld_obs: str = "relative"
    """What Meta-World policies read (``ilkit bench suite``'s ``metaworld_obs``)."""
    episodes: int = 50
    """Evaluation episodes per row (seeds 1000..)."""
    seed: int = 0
    """First demonstration seed, training seed."""
    fps: float | None = None
    """Control rate the operators record at (default the recorder's: the env's rate, at most 30)."""
    out: str = "runs/bench-interfaces"

    def __post_init__(self) -> None:
        if not self.envs or not self.interfaces or not self.demos:
            raise IlkitError("bench interfaces: envs, interfaces and demos must be non-empty")
        bad = [i for i in self.interfaces if i not in INTERFACES]
        if bad:
            raise IlkitError(f"bench interfaces: interface {bad[0]!r} is not one of {', '.join(INTERFACES)}")
        if min(self.demos) < 1 or self.episodes < 1:
            raise IlkitError("bench interfaces: demos and episodes must be >= 1")
        check_metaworld_obs(self.metaworld_obs)
        p = self.policy
        check_spec(p, discrete=False)


def action_jerk(actions: list[np.ndarray]) -> float:
    """Mean ``||a_t - 2 a_{t-1} + a_{t-2}||`` over the steps of several (T, Da) action arrays."""
    parts = [np.linalg.norm(np.diff(np.asarray(a, np.float64).reshape(len(a), -1), n=2, axis=0), axis=1) for a in actions if len(a) > 2]
    return float(np.mean(np.concatenate(parts))) if parts else 0.0


def demos_for(env: str, interface: str, cfg: InterfacesConfig, env_kwargs: dict[str, Any]) -> tuple[Dataset, dict[str, Any]]:
    """The interface's dataset of at least max(demos) episodes (recorded now where missing) and its recording facts."""
    n = max(cfg.demos)
    path = Path(cfg.out) / env.replace("/", "-") / interface
    if interface == "scripted":
        ds = ensure_demos(env, path, n, seed=cfg.seed, env_kwargs=env_kwargs, num_envs=1)
        return ds, {"latency_steps": 0, "kept": None}
    have = Dataset(path) if (path / "meta" / "info.json").is_file() else None
    if have is None or len(have) < n:
        s = record_with_operator(env, path, interface, n - (len(have) if have else 0), seed=cfg.seed, fps=cfg.fps, env_kwargs=env_kwargs)
        tries = s.saved + s.discarded
        kept = s.saved / tries if tries else None
    else:
        kept = None
    ds = Dataset(path)
    tags = ds.episodes[0].tags
    return ds, {"latency_steps": tags.get("latency_steps"), "kept": kept}


def run_interfaces(cfg: InterfacesConfig, log: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
    """Every (env, interface, demos) row, and one ``expert`` row per env."""
    for env in cfg.envs:
        if env_spec(env).expert is None:
            raise IlkitError(f"bench interfaces: env {env!r} has no scripted expert for the operators to pass through an interface")
    rows: list[dict[str, Any]] = []
    eval_seed = 1000 + cfg.seed
    p = cfg.policy
    for env in cfg.envs:
        env_kwargs, obs_dims = metaworld_view(env, cfg.metaworld_obs)
        expert, _ = evaluate_expert(env, cfg.episodes, seed=eval_seed, env_kwargs=env_kwargs, num_envs=8)
        rows.append({"env": env, "interface": "expert", "demos": None, "policy": "expert", "success_rate": expert.success_rate,
                     "mean_return": expert.mean_return, "action_jerk": None, "latency_steps": None, "kept": None})
        for interface in cfg.interfaces:
            ds, facts = demos_for(env, interface, cfg, env_kwargs)
            for n in cfg.demos:
                episodes = list(range(n))
                run_dir = Path(cfg.out) / env.replace("/", "-") / f"run-{interface}-{p.head}-d{n}-s{cfg.train.steps}"
                shape = {**{k: v for k, v in asdict(p).items() if k != "head"}, "obs_dims": obs_dims}
                policy, _ = train_on_dataset(ds, p.head, replace(cfg.train, seed=cfg.seed, progress=False), run_dir, episodes=episodes, **shape)
                report, _ = evaluate_policy(policy, env, cfg.episodes, seed=eval_seed, env_kwargs=env_kwargs, num_envs=8)
                jerk = action_jerk([ds.load_episode(i).action for i in episodes])
                rows.append({"env": env, "interface": interface, "demos": n, "policy": p.head, "success_rate": report.success_rate,
                             "mean_return": report.mean_return, "action_jerk": jerk, **facts,
                             "demo_steps": int(sum(ds.episodes[i].length for i in episodes))})
                if log is not None:
                    log(table(rows[-1:], COLUMNS))
    return rows


def render_text(rows: list[dict[str, Any]], cfg: InterfacesConfig) -> str:
    return "\n".join([f"bench interfaces: {cfg.policy.head} on {', '.join(map(str, cfg.demos))} demos per interface, "
                      f"{cfg.train.steps} steps, {cfg.episodes} evaluation episodes (seeds {1000 + cfg.seed}..)", table(rows, COLUMNS)])

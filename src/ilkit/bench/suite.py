"""``ilkit bench suite``: behaviour cloning on real benchmarks, against the expert on the same seeds.

Per task: collect N expert demos (seeds 0.., successful ones kept), train one policy, evaluate it on
``episodes`` seeded episodes (seeds 1000..) and the expert on the same seeds; report success, return and
training wall time. Targets (from the issue), printed as pass/fail:

- Meta-World: mean success >= 90% over the Meta-World tasks, from 10 demos each, <= 10 min training per task;
- LunarLander: mean return >= 95% of the expert's, from 50 demos.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

from ilkit.algos import TrainConfig, train_ensemble, train_on_dataset
from ilkit.algos.bc import check_settings
from ilkit.collect.recorder import ensure_demos
from ilkit.data import Dataset
from ilkit.envs.registry import env_spec, make_env
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_expert, evaluate_policy
from ilkit.eval.report import table

METAWORLD_TASKS = ["metaworld/reach-v3", "metaworld/push-v3", "metaworld/door-open-v3",
                   "metaworld/drawer-close-v3", "metaworld/button-press-v3"]
# pusht is left out: it has no scripted expert reaching 80% success (see envs/pusht.py).
DEFAULT_TASKS = [*METAWORLD_TASKS, "lunarlander"]
COLUMNS = ["env", "policy", "demos", "success_rate", "expert_success_rate", "mean_return", "expert_mean_return",
           "return_ratio", "train_seconds", "eval_episodes"]

METAWORLD_TARGET = 0.90
METAWORLD_TARGET_DEMOS = 10
TRAIN_SECONDS_LIMIT = 600.0
LUNAR_TARGET_RATIO = 0.95
LUNAR_TARGET_DEMOS = 50
METAWORLD_OBS = ("full", "relative")


@dataclass
class SuiteConfig:
    """What one ``ilkit bench suite`` run does (the training recipe is the same for every task)."""

    tasks: list[str] = field(default_factory=lambda: list(DEFAULT_TASKS))
    """ENV names to run."""
    demos: int = 10
    """Expert demos per task."""
    policy: str = "mse"
    """Head for tasks with continuous actions (any name in the head registry)."""
    discrete_policy: str = "categorical"
    """Head for tasks with discrete actions (lunarlander)."""
    steps: int = 2000
    """Training steps per task."""
    batch_size: int = 256
    chunk: int = 1
    """Actions per prediction (k)."""
    n_obs: int = 1
    """Observation history length."""
    hidden: int = 256
    depth: int = 3
    lr: float = 1e-3
    obs_noise: float = 0.0
    """Std of the Gaussian noise added to normalized observations in training (augmentation; 0 = off)."""
    metaworld_obs: str = "full"
    """What Meta-World policies read: ``full`` (the 39 numbers) or ``relative`` (the env's ``obs=relative``
    offsets, gripper and object orientation only: ``metaworld.RELATIVE_POLICY_DIMS``). Experts read the 39."""
    execute: str | None = None
    """Executor for evaluation (default: the policy's own, open-loop)."""
    episodes: int = 50
    """Evaluation episodes per task (policy and expert, seeds 1000..)."""
    num_envs: int = 1
    """Envs run in parallel during evaluation (one process each when > 1)."""
    seed: int = 0
    ensemble: int = 1
    """Policies per task, trained from seeds seed..seed+N-1 and acting as one (``ilkit train --ensemble``)."""
    out: str = "runs/bench-suite"
    """Where demos and checkpoints go (demos are reused when a directory already holds enough)."""

    def __post_init__(self) -> None:
        if self.demos < 1 or self.episodes < 1 or self.steps < 1 or self.num_envs < 1 or self.ensemble < 1:
            raise IlkitError("--demos, --episodes, --steps, --num-envs and --ensemble must be >= 1")
        check_metaworld_obs(self.metaworld_obs)
        shape = dict(chunk=self.chunk, n_obs=self.n_obs, hidden=self.hidden, depth=self.depth)
        try:
            check_settings(self.policy, discrete=False, execute=self.execute, **shape)
            check_settings(self.discrete_policy, discrete=True, execute=self.execute, **shape)
            TrainConfig(steps=self.steps, batch_size=self.batch_size, lr=self.lr, obs_noise=self.obs_noise)
        except IlkitError as e:
            raise IlkitError(f"bench suite: {e} (--policy is for continuous-action tasks, --discrete-policy for discrete ones)"
                             if "actions, not" in str(e) else f"bench suite: {e}") from None


def _slug(env: str) -> str:
    return env.replace("/", "-")


def check_metaworld_obs(mode: str) -> None:
    """A one-line error unless ``mode`` is a ``--metaworld-obs`` value."""
    if mode not in METAWORLD_OBS:
        raise IlkitError(f"--metaworld-obs must be one of {', '.join(METAWORLD_OBS)}, got {mode!r}")


def metaworld_view(env: str, mode: str) -> tuple[dict[str, Any], list[int] | None]:
    """(env kwargs, policy obs_dims) for ``env`` under ``--metaworld-obs MODE``; other envs are unchanged."""
    if mode == "relative" and env.startswith("metaworld/"):
        from ilkit.envs.metaworld import RELATIVE_POLICY_DIMS

        return {"obs": "relative"}, list(RELATIVE_POLICY_DIMS)
    return {}, None


def _head_for(env: str, cfg: SuiteConfig) -> str:
    """The head for ``env``'s action kind (both were checked against their kinds by SuiteConfig)."""
    probe = make_env(env)
    discrete = isinstance(probe.action_space, gym.spaces.Discrete)
    probe.close()
    return cfg.discrete_policy if discrete else cfg.policy


def run_task(env: str, cfg: SuiteConfig) -> dict[str, Any]:
    """One row: collect, train, evaluate policy and expert on the same seeds."""
    head = _head_for(env, cfg)
    root = Path(cfg.out) / _slug(env)
    env_kwargs, obs_dims = metaworld_view(env, cfg.metaworld_obs)
    path = root / ("demos" + "".join(f"-{k}-{v}" for k, v in sorted(env_kwargs.items())))  # kept, topped up by later runs
    ds = ensure_demos(env, path, cfg.demos, seed=cfg.seed, env_kwargs=env_kwargs, num_envs=1)
    episodes = list(range(cfg.demos))  # exactly N demos even if the directory holds more
    tcfg = TrainConfig(steps=cfg.steps, batch_size=cfg.batch_size, lr=cfg.lr, obs_noise=cfg.obs_noise, seed=cfg.seed, progress=False)
    noise = f"-n{cfg.obs_noise:g}" if cfg.obs_noise else ""
    members = f"-e{cfg.ensemble}" if cfg.ensemble > 1 else ""
    view = "-relative" if obs_dims is not None else ""
    run_dir = root / f"run-{head}-d{cfg.demos}-k{cfg.chunk}-o{cfg.n_obs}-w{cfg.hidden}x{cfg.depth}-s{cfg.steps}{noise}{members}{view}"
    shape = dict(episodes=episodes, chunk=cfg.chunk, n_obs=cfg.n_obs, hidden=cfg.hidden, depth=cfg.depth, obs_dims=obs_dims)
    if cfg.ensemble > 1:
        policy, res = train_ensemble(ds, head, tcfg, cfg.ensemble, run_dir, **shape)
    else:
        policy, res = train_on_dataset(ds, head, tcfg, run_dir, **shape)
    start = time.perf_counter()
    eval_seed = 1000 + cfg.seed
    parallel = cfg.num_envs > 1
    report, _ = evaluate_policy(policy, env, cfg.episodes, seed=eval_seed, execute=cfg.execute,
                                num_envs=cfg.num_envs, parallel=parallel, env_kwargs=env_kwargs)
    expert, _ = evaluate_expert(env, cfg.episodes, seed=eval_seed, num_envs=cfg.num_envs, parallel=parallel,
                                env_kwargs=env_kwargs)
    return {
        "env": env, "policy": head, "demos": cfg.demos,
        "success_rate": report.success_rate, "mean_return": report.mean_return,
        "expert_success_rate": expert.success_rate, "expert_mean_return": expert.mean_return,
        "return_ratio": report.mean_return / expert.mean_return if expert.mean_return else None,
        "train_seconds": res.seconds, "eval_episodes": report.episodes,
        "train_steps": cfg.steps, "ensemble": cfg.ensemble, "obs_noise": cfg.obs_noise,
        "observation": "relative" if obs_dims is not None else "full", "chunk": cfg.chunk, "n_obs": cfg.n_obs, "hidden": cfg.hidden, "depth": cfg.depth,
        "execute": report.execute,
        "demo_steps": int(sum(ds.episodes[i].length for i in episodes)), "eval_seconds": time.perf_counter() - start,
    }


def targets(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Pass/fail of the issue's targets, for the rows that measure them."""
    out: list[dict[str, Any]] = []
    mw = [r for r in rows if r["env"].startswith("metaworld/")]
    if mw:
        mean = sum(r["success_rate"] for r in mw) / len(mw)
        slowest = max(r["train_seconds"] for r in mw)
        demos = sorted({r["demos"] for r in mw})
        applies = demos == [METAWORLD_TARGET_DEMOS] and len(mw) == len(METAWORLD_TASKS)
        ok = mean >= METAWORLD_TARGET and slowest <= TRAIN_SECONDS_LIMIT
        out.append({"target": f"Meta-World mean success >= {METAWORLD_TARGET:.0%} over the {len(METAWORLD_TASKS)} default tasks "
                              f"from {METAWORLD_TARGET_DEMOS} demos, <= {TRAIN_SECONDS_LIMIT / 60:.0f} min training per task",
                    "measured": f"{mean:.3f} over {len(mw)} tasks from {demos} demos, slowest training {slowest:.0f}s",
                    "result": ("pass" if ok else "fail") if applies else "not measured (needs all default Meta-World tasks at 10 demos)"})
    for r in rows:
        if r["env"].startswith("lunarlander"):
            ratio = r["return_ratio"]
            applies = r["demos"] == LUNAR_TARGET_DEMOS
            ok = ratio is not None and ratio >= LUNAR_TARGET_RATIO
            out.append({"target": f"{r['env']}: mean return >= {LUNAR_TARGET_RATIO:.0%} of the expert's from {LUNAR_TARGET_DEMOS} demos",
                        "measured": f"{ratio:.3f} of the expert's ({r['mean_return']:.1f} vs {r['expert_mean_return']:.1f}) from {r['demos']} demos"
                        if ratio is not None else "expert mean return is 0",
                        "result": ("pass" if ok else "fail") if applies else f"not measured (needs {LUNAR_TARGET_DEMOS} demos)"})
    return out


def run_suite(cfg: SuiteConfig, log: Any = None) -> tuple[list[dict[str, Any]], list[dict[str, Any]], str]:
    """Runs every task; returns rows, target verdicts and the text to print."""
    for env in cfg.tasks:  # unknown names, and tasks no scripted expert can demonstrate, fail before any work
        if env_spec(env).expert is None:
            raise IlkitError(f"bench suite: task {env!r} has no scripted expert to collect demos from")
    rows = []
    for env in cfg.tasks:
        rows.append(run_task(env, cfg))
        if log is not None:
            log(table(rows[-1:], COLUMNS))
    verdicts = targets(rows)
    lines = [f"bench suite: {cfg.demos} demos, {cfg.steps} steps, obs noise {cfg.obs_noise:g}, chunk {cfg.chunk}, n_obs {cfg.n_obs}, "
             f"Meta-World observation {cfg.metaworld_obs}, "
             f"{cfg.episodes} evaluation episodes per task (seeds {1000 + cfg.seed}..)", table(rows, COLUMNS)]
    lines += [f"{v['result'].upper() if v['result'] in ('pass', 'fail') else v['result']}: {v['target']} -- measured {v['measured']}"
              for v in verdicts]
    return rows, verdicts, "\n".join(lines)


def config_json(cfg: SuiteConfig) -> dict[str, Any]:
    return asdict(cfg)

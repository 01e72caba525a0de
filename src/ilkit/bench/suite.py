"""``ilkit bench suite``: behaviour cloning on real benchmarks, against the expert on the same seeds.

Per task: collect N expert demos (seeds 0.., successful ones kept), train one policy, evaluate it on
``episodes`` seeded episodes (seeds 1000..) and the expert on the same seeds; report success, return and
training wall time. Targets (from the issue), printed as pass/fail:

- Meta-World: mean success >= 90% over the Meta-World tasks, from 10 demos each, <= 10 min training per task;
- LunarLander: mean return >= 95% of the expert's, from 50 demos.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym

from ilkit.algos import TrainConfig, train_ensemble, train_on_dataset
from ilkit.algos.bc import check_settings
from ilkit.collect.recorder import ensure_demos
from ilkit.envs.registry import env_spec, make_env
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_expert, evaluate_policy
from ilkit.eval.report import table
from ilkit.policies.config import PolicySpec

METAWORLD_TASKS = ["metaworld/reach-v3", "metaworld/push-v3", "metaworld/door-open-v3",
                   "metaworld/drawer-close-v3", "metaworld/button-press-v3"]
# pusht is not a default task (its expert plans, seconds an episode): add it with --tasks.
DEFAULT_TASKS = [*METAWORLD_TASKS, "lunarlander"]
COLUMNS = ["env", "policy", "demos", "success_rate", "expert_success_rate", "mean_return", "expert_mean_return",
           "return_ratio", "train_seconds", "eval_episodes"]

METAWORLD_TARGET = 0.90
METAWORLD_TARGET_DEMOS = 10
TRAIN_SECONDS_LIMIT = 600.0
LUNAR_TARGET_RATIO = 0.95
LUNAR_TARGET_DEMOS = 50
METAWORLD_OBS = ("full", "relative")


def _suite_train() -> TrainConfig:
    return TrainConfig(steps=2000, progress=False)


@dataclass
class SuiteConfig:
    """What one ``ilkit bench suite`` run does (the training recipe is the same for every task)."""

    tasks: list[str] = field(default_factory=lambda: list(DEFAULT_TASKS))
    """ENV names to run."""
    demos: int = 10
    """Expert demos per task."""
    policy: PolicySpec = field(default_factory=PolicySpec)
    """The policy of tasks with continuous actions; ``policy.head`` is replaced by ``discrete_policy`` on
    discrete ones (its other fields apply to both)."""
    discrete_policy: str = "categorical"
    """Head for tasks with discrete actions (lunarlander)."""
    train: TrainConfig = field(default_factory=_suite_train)
    """Optimisation of every task's policy (its seed is ``seed``)."""
    metaworld_obs: str = "full"
    """What Meta-World policies read: ``full`` (the 39 numbers) or ``relative`` (the env's ``obs=relative``
    offsets, gripper and object orientation only: ``metaworld.RELATIVE_POLICY_DIMS``). Experts read the 39."""
    execute: str | None = None
    """Executor for evaluation (default: the policy's own, ``policy.execute``)."""
    episodes: int = 50
    """Evaluation episodes per task (policy and expert, seeds 1000..)."""
    num_envs: int = 1
    """Envs run in parallel during evaluation (one process each when > 1)."""
    seed: int = 0
    ensemble: int = 1
    """Policies per task, trained from seeds seed..seed+N-1 and acting as one (``ilkit train``'s ``ensemble.members``)."""
    out: str = "runs/bench-suite"
    """Where demos and checkpoints go (demos are reused when a directory already holds enough)."""

    def __post_init__(self) -> None:
        if self.demos < 1 or self.episodes < 1 or self.num_envs < 1 or self.ensemble < 1:
            raise IlkitError("demos, episodes, num_envs and ensemble must be >= 1")
        check_metaworld_obs(self.metaworld_obs)
        p = self.policy
        shape = dict(chunk=p.chunk, n_obs=p.n_obs, hidden=p.hidden, depth=p.depth, head_kwargs=p.head_kwargs)
        try:
            check_settings(p.head, discrete=False, execute=self.execute or p.execute, **shape)
            check_settings(self.discrete_policy, discrete=True, execute=self.execute or p.execute, **shape)
        except IlkitError as e:
            raise IlkitError(f"bench suite: {e} (policy.head is for continuous-action tasks, discrete_policy for discrete ones)"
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
    return cfg.discrete_policy if discrete else cfg.policy.head


def run_task(env: str, cfg: SuiteConfig) -> dict[str, Any]:
    """One row: collect, train, evaluate policy and expert on the same seeds."""
    head = _head_for(env, cfg)
    root = Path(cfg.out) / _slug(env)
    env_kwargs, obs_dims = metaworld_view(env, cfg.metaworld_obs)
    path = root / ("demos" + "".join(f"-{k}-{v}" for k, v in sorted(env_kwargs.items())))  # kept, topped up by later runs
    ds = ensure_demos(env, path, cfg.demos, seed=cfg.seed, env_kwargs=env_kwargs, num_envs=1)
    episodes = list(range(cfg.demos))  # exactly N demos even if the directory holds more
    tcfg = replace(cfg.train, seed=cfg.seed, progress=False)
    p = cfg.policy
    noise = f"-n{tcfg.obs_noise:g}" if tcfg.obs_noise else ""
    members = f"-e{cfg.ensemble}" if cfg.ensemble > 1 else ""
    view = "-relative" if obs_dims is not None else ""
    run_dir = root / f"run-{head}-d{cfg.demos}-k{p.chunk}-o{p.n_obs}-w{p.hidden}x{p.depth}-s{tcfg.steps}{noise}{members}{view}"
    shape = {**{k: v for k, v in asdict(p).items() if k != "head"}, "obs_dims": obs_dims}
    if cfg.ensemble > 1:
        policy, res = train_ensemble(ds, head, tcfg, cfg.ensemble, run_dir, episodes=episodes, **shape)
    else:
        policy, res = train_on_dataset(ds, head, tcfg, run_dir, episodes=episodes, **shape)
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
        "train_steps": tcfg.steps, "ensemble": cfg.ensemble, "obs_noise": tcfg.obs_noise,
        "observation": "relative" if obs_dims is not None else "full", "chunk": p.chunk, "n_obs": p.n_obs, "hidden": p.hidden, "depth": p.depth,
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
    p, t = cfg.policy, cfg.train
    lines = [f"bench suite: {cfg.demos} demos, {t.steps} steps, obs noise {t.obs_noise:g}, chunk {p.chunk}, n_obs {p.n_obs}, "
             f"Meta-World observation {cfg.metaworld_obs}, "
             f"{cfg.episodes} evaluation episodes per task (seeds {1000 + cfg.seed}..)", table(rows, COLUMNS)]
    lines += [f"{v['result'].upper() if v['result'] in ('pass', 'fail') else v['result']}: {v['target']} -- measured {v['measured']}"
              for v in verdicts]
    return rows, verdicts, "\n".join(lines)

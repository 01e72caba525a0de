"""``ilkit bench suite``: behaviour cloning on real benchmarks, against the expert on the same seeds.

Per task: collect N expert demos (seeds 0.., successful ones kept), train one policy, evaluate it on
``episodes`` seeded episodes (seeds 1000..) and the expert on the same seeds; report success, return and
training wall time. One recipe (this config) serves every task. ``tasks: [all]`` and ``groups`` select
Meta-World's 50 tasks or its difficulty groups (``ilkit.bench.metaworld_tasks``); the report, the targets
and the figure are ``ilkit.bench.suite_report``'s.

Resumable: each task's row is appended to ``OUT/rows.jsonl`` (fsynced) as soon as it is measured, tagged
with the recipe's key (``recipe_key``: a hash of every setting but ``tasks``, ``groups`` and ``out``). A
rerun reuses the rows of its own recipe and runs only the tasks that have none, so a killed sweep
continues where it stopped and a sweep of more tasks (``--group easy`` then ``--tasks all``) runs only the
new ones. Rows of other recipes stay in the file and are not used; checkpoints of different recipes go to
different folders (the key ends their names). One sweep at a time may write to an OUT.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym

from ilkit.algos import TrainConfig, train_ensemble, train_on_dataset
from ilkit.algos.bc import check_settings
from ilkit.bench import metaworld_tasks, suite_report
from ilkit.collect.recorder import ensure_demos
from ilkit.config import to_dict
from ilkit.data.jsonl import append_jsonl, read_jsonl
from ilkit.envs.registry import env_spec, make_env
from ilkit.errors import IlkitError
from ilkit.eval import evaluate_expert, evaluate_policy
from ilkit.policies.config import PolicySpec

ROWS_FILE = "rows.jsonl"
PLOT_FILE = "suite.png"

METAWORLD_TASKS = list(suite_report.DEFAULT_MW_TASKS)
# pusht is not a default task (its expert plans, seconds an episode): add it with --tasks.
DEFAULT_TASKS = [*METAWORLD_TASKS, "lunarlander"]
METAWORLD_OBS = ("full", "relative")


def _suite_train() -> TrainConfig:
    return TrainConfig(steps=2000, progress=False)


@dataclass
class SuiteConfig:
    """What one ``ilkit bench suite`` run does (the training recipe is the same for every task)."""

    tasks: list[str] | None = None
    """ENV names to run; ``all`` stands for Meta-World's 50 tasks (None: the five Meta-World tasks above and
    lunarlander, or only ``groups`` where that names some)."""
    groups: list[str] = field(default_factory=list)
    """Meta-World difficulty groups whose tasks run too: easy, medium, hard, very-hard."""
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
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Env options of every task, for its demos, its policy's evaluation and the expert's (e.g. ``{obs: pixels,
    image_size: 64}``: a camera image plus proprioception). The expert acts from the state whatever the
    observation, so with ``obs: pixels`` its evaluation runs without pixels (the same episodes, no rendering)."""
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
    """Where demos, checkpoints, ``rows.jsonl`` and ``suite.png`` go (demos are reused when a directory already
    holds enough; rows when they are of this recipe)."""

    def __post_init__(self) -> None:
        if self.demos < 1 or self.episodes < 1 or self.num_envs < 1 or self.ensemble < 1:
            raise IlkitError("demos, episodes, num_envs and ensemble must be >= 1")
        check_metaworld_obs(self.metaworld_obs)
        for g in self.groups:
            metaworld_tasks.check_group(g)
        if "obs" in self.env_kwargs and self.metaworld_obs != "full":
            raise IlkitError(f"bench suite: env_kwargs.obs={self.env_kwargs['obs']!r} and metaworld_obs={self.metaworld_obs!r} "
                             "both choose the observation: set only one")
        if self.tasks is not None and not self.tasks and not self.groups:
            raise IlkitError("bench suite: tasks is empty and no groups are named: nothing to run")
        p = self.policy
        shape = dict(chunk=p.chunk, n_obs=p.n_obs, hidden=p.hidden, depth=p.depth, head_kwargs=p.head_kwargs)
        try:
            check_settings(p.head, discrete=False, execute=self.execute or p.execute, **shape)
            check_settings(self.discrete_policy, discrete=True, execute=self.execute or p.execute, **shape)
        except IlkitError as e:
            raise IlkitError(f"bench suite: {e} (policy.head is for continuous-action tasks, discrete_policy for discrete ones)"
                             if "actions, not" in str(e) else f"bench suite: {e}") from None

    def task_list(self) -> list[str]:
        """The ENV names this run measures, in order (``all`` and ``groups`` expanded, each once)."""
        tasks = self.tasks if self.tasks is not None else ([] if self.groups else list(DEFAULT_TASKS))
        return metaworld_tasks.select(tasks, self.groups)


def recipe_key(cfg: SuiteConfig) -> str:
    """12 hex digits naming ``cfg``'s recipe: every setting but which tasks run (``tasks``, ``groups``), ``out``
    and ``train.progress`` (a progress bar changes no result)."""
    recipe = {k: v for k, v in to_dict(cfg).items() if k not in ("tasks", "groups", "out")}
    recipe["train"].pop("progress", None)
    return hashlib.sha256(json.dumps(recipe, sort_keys=True).encode()).hexdigest()[:12]


def _observation(env_kwargs: dict[str, Any], relative: bool) -> str:
    """The row's ``observation``: ``pixels``, ``relative`` or ``full``."""
    if env_kwargs.get("obs") == "pixels":
        return "pixels"
    return "relative" if relative else "full"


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
    started = time.perf_counter()
    head = _head_for(env, cfg)
    root = Path(cfg.out) / _slug(env)
    view_kwargs, obs_dims = metaworld_view(env, cfg.metaworld_obs)
    env_kwargs = {**cfg.env_kwargs, **view_kwargs}
    observation = _observation(env_kwargs, obs_dims is not None)
    expert_kwargs = ({k: v for k, v in env_kwargs.items() if k not in ("obs", "image_size")} if observation == "pixels"
                     else env_kwargs)
    path = root / ("demos" + "".join(f"-{k}-{v}" for k, v in sorted(env_kwargs.items())))  # kept, topped up by later runs
    ds = ensure_demos(env, path, cfg.demos, seed=cfg.seed, env_kwargs=env_kwargs, num_envs=1)
    demo_seconds = time.perf_counter() - started
    episodes = list(range(cfg.demos))  # exactly N demos even if the directory holds more
    tcfg = replace(cfg.train, seed=cfg.seed, progress=False)
    p = cfg.policy
    noise = f"-n{tcfg.obs_noise:g}" if tcfg.obs_noise else ""
    members = f"-e{cfg.ensemble}" if cfg.ensemble > 1 else ""
    view = "" if observation == "full" else f"-{observation}"
    run_dir = root / f"run-{head}-d{cfg.demos}-k{p.chunk}-o{p.n_obs}-w{p.hidden}x{p.depth}-s{tcfg.steps}{noise}{members}{view}-{recipe_key(cfg)}"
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
                                env_kwargs=expert_kwargs)
    return {
        "env": env, "group": metaworld_tasks.group_of(env), "policy": head, "demos": cfg.demos,
        "success_rate": report.success_rate, "mean_return": report.mean_return,
        "expert_success_rate": expert.success_rate, "expert_mean_return": expert.mean_return,
        "return_ratio": report.mean_return / expert.mean_return if expert.mean_return else None,
        "train_seconds": res.seconds, "eval_episodes": report.episodes,
        "train_steps": tcfg.steps, "ensemble": cfg.ensemble, "obs_noise": tcfg.obs_noise,
        "observation": observation, "chunk": p.chunk, "n_obs": p.n_obs, "hidden": p.hidden, "depth": p.depth,
        "execute": report.execute,
        "demo_steps": int(sum(ds.episodes[i].length for i in episodes)), "demo_seconds": demo_seconds,
        "eval_seconds": time.perf_counter() - start, "task_seconds": time.perf_counter() - started,
        "recipe": recipe_key(cfg),
    }


def run_suite(cfg: SuiteConfig, log: Any = None, plot: str | Path | None = None) -> tuple[dict[str, Any], str]:
    """Runs every task of ``cfg`` that ``OUT/rows.jsonl`` holds no row of this recipe for, appending each row as it
    is measured, and writes the figure (``plot``, default ``OUT/suite.png``). Returns the JSON-ready result
    (bench, config, recipe, rows in task order, groups, targets, sweep_seconds, plot, reused) and the text to print."""
    tasks = cfg.task_list()
    for env in tasks:  # unknown names, and tasks no scripted expert can demonstrate, fail before any work
        if env_spec(env).expert is None:
            raise IlkitError(f"bench suite: task {env!r} has no scripted expert to collect demos from")
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / ROWS_FILE
    kept = read_jsonl(path)  # every recipe's rows: append_jsonl rewrites the file as these (dropping a torn tail)
    key = recipe_key(cfg)
    done = {r["env"]: r for r in kept if r.get("recipe") == key and "env" in r}
    rows, reused = [], []
    for i, env in enumerate(tasks):
        if env in done:
            rows.append(done[env])
            reused.append(env)
            continue
        row = run_task(env, cfg)
        append_jsonl(path, row, kept)
        kept.append(row)
        rows.append(row)
        if log is not None:
            log(f"[{i + 1}/{len(tasks)}] {env}: success {row['success_rate']:.2f} (expert {row['expert_success_rate']:.2f}), "
                f"training {row['train_seconds']:.0f} s, task {row['task_seconds']:.0f} s")
    p, t = cfg.policy, cfg.train
    view = _observation(cfg.env_kwargs, cfg.metaworld_obs == "relative")
    header = (f"bench suite: {cfg.demos} demos, {p.head} {p.hidden}x{p.depth}, {t.steps} steps, obs noise {t.obs_noise:g}, "
              f"chunk {p.chunk}, n_obs {p.n_obs}, Meta-World observation {view}, "
              f"{cfg.episodes} evaluation episodes per task (seeds {1000 + cfg.seed}..), recipe {key}")
    title = f"{p.head}, {view} observation, {cfg.demos} demos, {cfg.episodes} episodes a task"
    result = {"bench": "suite", "config": to_dict(cfg), "recipe": key,
              **suite_report.report(rows, Path(plot) if plot is not None else out / PLOT_FILE, title)}
    result["reused"] = reused
    return result, suite_report.render_text(header, result, reused, path)

"""Seeded evaluation of a policy or an expert: success, return, length, and env-specific rates."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.envs.registry import make_env, make_expert
from ilkit.errors import IlkitError
from ilkit.rollout.runner import EpisodeResult, ExpertAgent, PolicyAgent, run_episodes
from ilkit.policies.checkpoint import check_env_compatible


@dataclass
class EvalConfig:
    """``ilkit eval``'s settings."""

    env: str | None = None
    """ENV name (default: the policy's training env, under the options its demos were collected with)."""
    expert: str | None = None
    """Evaluate this expert of ``env`` instead of a policy."""
    episodes: int = 50
    seed: int = 1000
    """Episode i uses env seed seed + i (the same seeds for policy and expert)."""
    execute: str | None = None
    """Executor spec (default: the policy's): open-loop, receding:M, temporal:m, blend:M; with an inference
    delay wait:M, skip:M, async:M or rtc:M."""
    num_envs: int = 1
    """Envs run together, one worker process each when > 1."""
    deterministic: bool = False
    """The head's mean/mode instead of a draw (gaussian, mdn, categorical, ar)."""
    inference_steps: int | None = None
    """Sampling steps of diffusion/flow (no retraining)."""
    temperature: float | None = None
    """Softmax temperature of categorical/ar draws (no retraining)."""
    inference_delay: int = 0
    """Env steps a policy query takes (simulated): the env keeps acting on the old chunk meanwhile
    (``ilkit.execute.delay``); 0 = none."""
    video_episodes: int = 3
    """Episodes saved with ``--video``."""
    shift: bool = False
    """Measure covariate shift against the policy's demonstrations (``ilkit.eval.shift``)."""
    shift_plot: str | None = None
    """With ``shift``: save distance-to-demonstrations against time here (.png)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.episodes < 1 or self.num_envs < 1 or self.video_episodes < 1:
            raise IlkitError(f"episodes, num_envs and video_episodes must be >= 1, got {self.episodes}, {self.num_envs}, {self.video_episodes}")
        if self.inference_delay < 0:
            raise IlkitError(f"inference_delay must be >= 0 env steps, got {self.inference_delay}")


@dataclass
class EvalReport:
    """What ``ilkit eval --json`` prints (its last line)."""

    env: str
    agent: str
    episodes: int
    success_rate: float
    mean_return: float
    mean_length: float
    std_return: float
    seed: int
    collision_rate: float | None = None
    left_fraction: float | None = None
    right_fraction: float | None = None
    final_coverage: float | None = None
    """Mean over episodes of the last step's ``info["coverage"]`` (pusht: the goal area the block covers)."""
    execute: str | None = None
    queries_per_episode: float | None = None
    ms_per_step: float | None = None
    wall_seconds: float = 0.0
    failed_seeds: list[int] = field(default_factory=list)
    """Env seeds of the episodes that did not succeed, ascending: ``ilkit eval RUN --seed S --episodes 1 --video F``
    replays one."""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        extra = d.pop("extra")
        return {**d, **extra}


def summarize(results: list[EpisodeResult], env: str, agent: str, seed: int) -> EvalReport:
    """Aggregates episodes; fork-style infos add collision and left/right rates, pusht's the final coverage."""
    returns = np.array([r.total_return for r in results])
    succ = [r for r in results if r.success]
    report = EvalReport(
        env=env, agent=agent, episodes=len(results),
        success_rate=float(np.mean([r.success for r in results])),
        mean_return=float(returns.mean()), std_return=float(returns.std()),
        mean_length=float(np.mean([r.length for r in results])), seed=seed,
        failed_seeds=sorted(int(r.seed) for r in results if not r.success),
    )
    if all("collision" in r.info for r in results):
        report.collision_rate = float(np.mean([bool(r.info["collision"]) for r in results]))
    if all("coverage" in r.info for r in results):
        report.final_coverage = float(np.mean([float(r.info["coverage"]) for r in results]))
    if all("passed_side" in r.info for r in results):
        sides = [r.info["passed_side"] for r in succ]
        report.left_fraction = sides.count("left") / len(sides) if sides else 0.0
        report.right_fraction = sides.count("right") / len(sides) if sides else 0.0
    return report


def evaluate_policy(policy, env: str, episodes: int, *, seed: int = 0, execute: str | None = None,
                    num_envs: int = 16, render_episodes: int = 0, env_kwargs: dict[str, Any] | None = None,
                    parallel: bool = False, inference_delay: int = 0) -> tuple[EvalReport, list[EpisodeResult]]:
    """Runs ``episodes`` seeded episodes (seeds seed..seed+N-1) of ``policy``.

    ``num_envs`` envs run together (batched policy queries); ``parallel=True`` puts each in its own process.
    ``inference_delay`` > 0: each query's chunk arrives that many env steps late (``ilkit.execute.delay``);
    the report then names it in ``extra["inference_delay"]``.
    """
    env_kwargs = env_kwargs or {}
    render_mode = "rgb_array" if render_episodes else None
    probe = make_env(env, **env_kwargs)
    check_env_compatible(policy, probe, f"policy on env {env!r}")
    probe.close()
    agents: list[PolicyAgent] = []

    def make_agent(envs: list[gym.Env]) -> PolicyAgent:
        agents.append(PolicyAgent(policy, len(envs), execute=execute, seed=seed, delay=inference_delay))
        return agents[0]

    start = time.perf_counter()
    results = run_episodes(lambda: make_env(env, render_mode=render_mode, **env_kwargs), make_agent,
                           list(range(seed, seed + episodes)), num_envs=num_envs, render_episodes=render_episodes,
                           parallel=parallel)
    report = summarize(results, env, f"policy:{policy.config.head}", seed)
    if inference_delay:
        report.extra["inference_delay"] = inference_delay
    ctrl = agents[0].controller
    report.wall_seconds = time.perf_counter() - start
    report.execute = ctrl.execute
    total_steps = sum(r.length for r in results)
    report.queries_per_episode = ctrl.total_queries / max(1, len(results))
    report.ms_per_step = 1000 * ctrl.query_seconds / max(1, total_steps)
    return report, results


def evaluate_expert(env: str, episodes: int, *, seed: int = 0, expert: str = "scripted", num_envs: int = 16,
                    render_episodes: int = 0, env_kwargs: dict[str, Any] | None = None,
                    parallel: bool = False) -> tuple[EvalReport, list[EpisodeResult]]:
    """The same report for the env's expert on the same seeds."""
    env_kwargs = env_kwargs or {}
    render_mode = "rgb_array" if render_episodes else None

    def make_agent(envs: list[gym.Env]) -> ExpertAgent:
        return ExpertAgent([make_expert(env, e, expert) for e in envs], envs[0].action_space)

    start = time.perf_counter()
    results = run_episodes(lambda: make_env(env, render_mode=render_mode, **env_kwargs), make_agent,
                           list(range(seed, seed + episodes)), num_envs=num_envs, render_episodes=render_episodes,
                           parallel=parallel)
    report = summarize(results, env, f"expert:{expert}", seed)
    report.wall_seconds = time.perf_counter() - start
    return report, results

"""Recording demonstrations: run an expert through seeded episodes and append them to a dataset."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.data.dataset import Dataset
from ilkit.data.schema import ACTION, OBS, DatasetInfo, Feature
from ilkit.envs.registry import make_env, make_expert
from ilkit.errors import IlkitError
from ilkit.rollout.runner import EpisodeResult, ExpertAgent, NoisyExpertAgent, run_episodes


def dataset_info_for(env_name: str, env: gym.Env, env_kwargs: dict[str, Any] | None = None) -> DatasetInfo:
    """The feature schema of an env's observations and actions."""
    obs_space, act_space = env.observation_space, env.action_space
    if not isinstance(obs_space, gym.spaces.Box):
        raise IlkitError(f"env {env_name!r}: only Box observations are supported so far, got {obs_space}")
    if isinstance(act_space, gym.spaces.Discrete):
        action = Feature("int64", (1,), choices=int(act_space.n))
    elif isinstance(act_space, gym.spaces.Box):
        action = Feature("float32", act_space.shape)
    else:
        raise IlkitError(f"env {env_name!r}: unsupported action space {act_space}")
    fps = float(env.metadata.get("render_fps") or 10)
    obs = Feature("uint8" if obs_space.dtype == np.uint8 else "float32", obs_space.shape)
    return DatasetInfo(env_id=env_name, fps=fps, features={OBS: obs, ACTION: action}, extra={"env_kwargs": env_kwargs or {}})


def has_success_signal(result: EpisodeResult) -> bool:
    return "is_success" in result.info or "success" in result.info


@dataclass
class CollectReport:
    kept: int
    attempts: int
    successes: int
    dataset: Path


def collect(env_name: str, out: str | Path, episodes: int, *, seed: int = 0, expert: str = "scripted",
            keep: str = "success", env_kwargs: dict[str, Any] | None = None, num_envs: int = 8,
            max_attempts: int | None = None, parallel: bool = False, action_noise: float = 0.0) -> CollectReport:
    """Appends ``episodes`` expert episodes to dataset ``out`` (created if missing).

    ``keep="success"`` keeps only successful episodes when the env reports success (failures are
    retried with the next seed); ``keep="all"`` keeps failures too, with ``success: false``.
    ``parallel=True`` runs the ``num_envs`` envs in worker processes (same episodes).
    ``action_noise`` > 0 collects DART-style: the expert's action plus noise is executed and the
    expert's clean action is recorded (see ``NoisyExpertAgent``); the episode's tags say how much.
    Episodes are written in seed order, each as soon as every lower seed of its batch is written, so
    a kill loses the episodes in progress and those finished behind them (fewer than ``num_envs``).
    """
    if keep not in ("success", "all"):
        raise IlkitError(f"--keep {keep!r}: use success or all")
    if not 0 <= action_noise <= 10:
        raise IlkitError(f"--action-noise must be in [0, 10], got {action_noise}")
    if episodes < 1:
        raise IlkitError(f"--episodes must be >= 1, got {episodes}")
    env_kwargs = dict(env_kwargs or {})
    probe = make_env(env_name, **env_kwargs)
    make_expert(env_name, probe, expert)  # fail early on a missing expert
    ds = Dataset.create(out, dataset_info_for(env_name, probe, env_kwargs), exist_ok=True)
    probe.close()
    max_attempts = max_attempts or 5 * episodes + 20
    kept = attempts = successes = 0
    next_seed = seed
    while kept < episodes and attempts < max_attempts:
        # A little slack so that one failure does not cost a whole new batch (new envs) for one episode.
        batch = list(range(next_seed, next_seed + min(max_attempts - attempts, episodes - kept + 2)))
        next_seed += len(batch)

        waiting: dict[int, EpisodeResult] = {}  # finished, behind a lower seed still running
        due = batch[0]  # the batch's seeds are consecutive

        def finished(res: EpisodeResult) -> None:
            """Episodes finish in any order (shorter ones first); they are written in seed order, so a
            dataset's first n episodes are those of its lowest seeds whatever ``num_envs`` or the count."""
            nonlocal due
            waiting[res.seed] = res
            while due in waiting:
                record(waiting.pop(due))
                due += 1

        def record(res: EpisodeResult) -> None:
            nonlocal kept, successes, attempts
            if kept >= episodes:
                return  # a spare episode of the last batch, not needed: not an attempt
            attempts += 1
            successes += int(res.success)
            if keep == "success" and has_success_signal(res) and not res.success:
                return
            labels = res.extras["expert_action"] if action_noise > 0 else res.actions
            tags = {"expert": getattr(experts[0], "name", expert), "return": res.total_return}
            if action_noise > 0:
                tags["action_noise"] = action_noise
            ds.add_episode(res.obs, labels, res.rewards, res.terminated, res.truncated, source="expert",
                           interface=getattr(experts[0], "interface", "scripted"),
                           success=res.success if has_success_signal(res) else None, seed=res.seed, tags=tags)
            kept += 1

        experts: list[Any] = []

        def make_agent(envs: list[gym.Env]) -> Any:
            experts.extend(make_expert(env_name, e, expert) for e in envs)
            agent = ExpertAgent(experts, envs[0].action_space)
            return NoisyExpertAgent(agent, action_noise) if action_noise > 0 else agent

        run_episodes(lambda: make_env(env_name, **env_kwargs), make_agent, batch, num_envs=num_envs, on_episode=finished,
                     parallel=parallel)
    if kept < episodes:
        raise IlkitError(f"collect {env_name}: kept only {kept} of {episodes} episodes after {attempts} attempts (try --keep all)")
    return CollectReport(kept=kept, attempts=attempts, successes=successes, dataset=Path(out))


def collected(env_name: str, root: str | Path, episodes: int) -> Dataset:
    """Dataset ``root`` holding at least ``episodes`` expert episodes of ``env_name`` (seeds 0..), collecting
    only the missing ones, so a rerun into the same folder reuses what an earlier run recorded."""
    root = Path(root)
    ds = Dataset(root) if (root / "meta" / "info.json").exists() else None
    have = len(ds) if ds is not None else 0
    if have < episodes:
        collect(env_name, root, episodes - have, seed=have)
        ds = Dataset(root)
    return ds

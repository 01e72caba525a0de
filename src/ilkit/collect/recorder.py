"""Recording demonstrations: run an expert through seeded episodes and append them to a dataset."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.data.dataset import Dataset
from ilkit.data.schema import ACTION, OBS, DatasetInfo, Feature
from ilkit.envs.registry import make_env, make_expert
from ilkit.envs.spaces import obs_features, split_obs
from ilkit.errors import IlkitError
from ilkit.rollout.runner import EpisodeResult, ExpertAgent, NoisyExpertAgent, run_episodes


def dataset_info_for(env_name: str, env: gym.Env, env_kwargs: dict[str, Any] | None = None) -> DatasetInfo:
    """The feature schema of an env's observations and actions: a Box observation is ``observation.state``;
    a Dict one (``state`` and camera images, ``ilkit.envs.spaces.obs_features``) is ``observation.state``
    plus one uint8 ``observation.image[s.<camera>]`` feature (H, W, C) per camera."""
    obs_space, act_space = env.observation_space, env.action_space
    images: dict[str, Feature] = {}
    if isinstance(obs_space, gym.spaces.Dict):
        try:
            names = obs_features(obs_space)
        except ValueError as e:
            raise IlkitError(f"env {env_name!r}: {e}") from None
        if "state" not in names:
            raise IlkitError(f"env {env_name!r}: a Dict observation needs a 'state' entry (the low-dimensional part)")
        for key, name in names.items():
            sub = obs_space[key]
            if key != "state":
                if not (isinstance(sub, gym.spaces.Box) and sub.dtype == np.uint8 and len(sub.shape) == 3):
                    raise IlkitError(f"env {env_name!r}: observation {key!r} must be a uint8 (H, W, C) image, got {sub}")
                images[name] = Feature("uint8", sub.shape, codec="zstd")  # see ilkit bench storage
        obs_space = obs_space["state"]
    if not isinstance(obs_space, gym.spaces.Box):
        raise IlkitError(f"env {env_name!r}: only Box observations (or a Dict of a Box state and images) are supported, got {obs_space}")
    if isinstance(act_space, gym.spaces.Discrete):
        action = Feature("int64", (1,), choices=int(act_space.n))
    elif isinstance(act_space, gym.spaces.Box):
        action = Feature("float32", act_space.shape)
    else:
        raise IlkitError(f"env {env_name!r}: unsupported action space {act_space}")
    fps = float(env.metadata.get("render_fps") or 10)
    obs = Feature("uint8" if obs_space.dtype == np.uint8 else "float32", obs_space.shape)
    return DatasetInfo(env_id=env_name, fps=fps, features={OBS: obs, ACTION: action, **images}, extra={"env_kwargs": env_kwargs or {}})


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
    names = obs_features(probe.observation_space)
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
            columns = split_obs(res.obs, names)
            ds.add_episode(columns.pop(OBS), labels, res.rewards, res.terminated, res.truncated, source="expert",
                           interface=getattr(experts[0], "interface", "scripted"),
                           success=res.success if has_success_signal(res) else None, seed=res.seed, tags=tags, extra=columns or None)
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


def ensure_demos(env_name: str, path: str | Path, n: int, *, seed: int = 0, env_kwargs: dict[str, Any] | None = None,
                 **collect_kwargs: Any) -> Dataset:
    """A dataset at ``path`` with at least ``n`` episodes of ``env_name``, collecting only what it lacks.

    The one seed rule: an empty dataset is collected from ``seed`` on; one that holds episodes (a kill
    mid-collection, or a smaller earlier run) continues after the highest seed it holds, so no seed is
    used twice. ``collect_kwargs`` go to ``collect`` (``expert``, ``keep``, ``num_envs``, ...).
    """
    path = Path(path)
    have = Dataset(path) if (path / "meta" / "info.json").is_file() else None
    if have is not None and len(have) >= n:
        return have
    seeds = [m.seed for m in have.episodes if m.seed is not None] if have is not None else []
    if have is not None and len(seeds) < len(have):
        raise IlkitError(f"dataset {path}: episodes without a seed (not collected by ilkit), so the next seed is unknown")
    collect(env_name, path, n - (len(have) if have is not None else 0), seed=max(seeds) + 1 if seeds else seed,
            env_kwargs=env_kwargs, **collect_kwargs)
    return Dataset(path)


@dataclass
class CollectConfig:
    """``ilkit collect``'s settings (``collect``'s arguments; it checks them)."""

    env: str = "fork"
    """ENV name."""
    episodes: int = 50
    """Episodes to keep."""
    expert: str = "scripted"
    """Who demonstrates."""
    seed: int = 0
    """First env seed; later episodes take the next seeds."""
    keep: str = "success"
    """``success``: keep successful episodes only (where the env reports success); ``all``: failures too."""
    num_envs: int = 1
    """Envs run together, one worker process each when > 1."""
    action_noise: float = 0.0
    """DART: execute the expert's action plus noise (std x half-range), record the clean action."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Env options (``--env-kwargs k=v``)."""

"""The episode runner: seeded episodes over a few envs in lockstep, driven by an agent.

An agent is anything with ``reset(slot, seed)`` and ``act(obs, active) -> actions``. ``PolicyAgent``
wraps a policy (through the controller, so chunks always go through an executor), ``ExpertAgent`` wraps
one expert per env. Mixtures and gates (DAgger) are agents too; they may publish per-step extras
(``step_extras``: name -> (B, ...) array) that the runner stores with the episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, Sequence

import gymnasium as gym
import numpy as np

from ilkit.execute.controller import Controller


class Agent(Protocol):
    def reset(self, slot: int, seed: int) -> None: ...

    def act(self, obs: np.ndarray, active: np.ndarray) -> np.ndarray: ...


def to_env_action(action: np.ndarray, space: gym.Space) -> Any:
    """A (Da,) array from an agent -> what ``env.step`` takes."""
    if isinstance(space, gym.spaces.Discrete):
        return int(np.asarray(action).reshape(-1)[0])
    return np.asarray(action, dtype=space.dtype).reshape(space.shape)


def from_env_action(action: Any, space: gym.Space) -> np.ndarray:
    """What an expert returns -> a (Da,) array as stored in datasets."""
    if isinstance(space, gym.spaces.Discrete):
        return np.array([int(np.asarray(action).reshape(-1)[0])], dtype=np.int64)
    return np.asarray(action, dtype=np.float32).reshape(-1)


class PolicyAgent:
    """A policy as an agent: one controller (history + executor per slot) batching all queries."""

    def __init__(self, policy, num_envs: int, execute: str | None = None, seed: int | None = None) -> None:
        self.controller = Controller(policy, num_envs=num_envs, execute=execute, seed=seed)

    def reset(self, slot: int, seed: int) -> None:
        self.controller.reset([slot])

    def act(self, obs: np.ndarray, active: np.ndarray) -> np.ndarray:
        return self.controller.act(obs, active)


class ExpertAgent:
    """One expert per env slot (experts may keep per-episode state, such as the side they chose)."""

    def __init__(self, experts: Sequence[Any], action_space: gym.Space) -> None:
        self.experts = list(experts)
        self.space = action_space

    def reset(self, slot: int, seed: int) -> None:
        self.experts[slot].reset(seed=seed)

    def act(self, obs: np.ndarray, active: np.ndarray) -> np.ndarray:
        rows = [from_env_action(self.experts[i].act(obs[i]), self.space) if active[i] else None for i in range(len(obs))]
        proto = next(r for r in rows if r is not None)
        return np.stack([r if r is not None else np.zeros_like(proto) for r in rows])


@dataclass
class EpisodeResult:
    """One finished episode: per-step arrays (T, ...) and its final info."""

    index: int
    seed: int
    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    info: dict[str, Any]
    extras: dict[str, np.ndarray] = field(default_factory=dict)
    frames: list[np.ndarray] = field(default_factory=list)

    @property
    def length(self) -> int:
        return len(self.actions)

    @property
    def total_return(self) -> float:
        return float(self.rewards.sum())

    @property
    def success(self) -> bool:
        return bool(self.info.get("is_success", self.info.get("success", False)))


def run_episodes(
    make_env: Callable[[], gym.Env],
    make_agent: Callable[[list[gym.Env]], Agent],
    seeds: Sequence[int],
    *,
    num_envs: int = 16,
    agent_seeds: Sequence[int] | None = None,
    render_episodes: int = 0,
    max_steps: int | None = None,
    on_episode: Callable[[EpisodeResult], None] | None = None,
    parallel: bool = False,
) -> list[EpisodeResult]:
    """Runs one episode per seed, ``num_envs`` at a time in lockstep; returns them in seed order.

    ``make_agent`` gets the env instances (experts bind to them); it may return a bare policy, which is
    then driven through ``PolicyAgent`` (its ``config.execute`` executor). ``agent_seeds`` seed each episode's
    agent state (an expert's random choices); default: the env seed + 10_000. Episodes with index <
    ``render_episodes`` keep their rendered frames. ``on_episode`` is called as each one finishes.
    ``parallel=True`` steps each env in its own process (``ilkit.execute.vector``) with the same
    results; ``make_agent`` then gets one main-process env repeated, to read properties from, not to step.
    """
    n = len(seeds)
    agent_seeds = list(agent_seeds) if agent_seeds is not None else [s + 10_000 for s in seeds]
    if parallel and n > 0:
        from ilkit.execute.vector import run_episodes_parallel

        return run_episodes_parallel(make_env, make_agent, seeds, agent_seeds, num_envs, render_episodes, max_steps, on_episode)
    envs = [make_env() for _ in range(max(1, min(num_envs, n)))]
    agent = make_agent(envs)
    if not hasattr(agent, "act") and hasattr(agent, "predict_action_chunk"):
        # A bare policy: drive it through its executor rather than fail (or, worse, take chunk[0]).
        agent = PolicyAgent(agent, len(envs))
    slot_episode = [-1] * len(envs)  # episode index running in each slot
    obs = [None] * len(envs)
    buffers: list[dict[str, list]] = [{} for _ in envs]
    results: list[EpisodeResult | None] = [None] * n
    next_episode = 0

    def start(slot: int) -> None:
        nonlocal next_episode
        if next_episode >= n:
            slot_episode[slot] = -1
            return
        e = next_episode
        next_episode += 1
        slot_episode[slot] = e
        o, _ = envs[slot].reset(seed=int(seeds[e]))
        agent.reset(slot, int(agent_seeds[e]))
        obs[slot] = o
        buffers[slot] = {"obs": [], "actions": [], "rewards": [], "terminated": [], "truncated": [], "frames": [], "extras": {}}
        if e < render_episodes:
            buffers[slot]["frames"].append(envs[slot].render())

    for slot in range(len(envs)):
        start(slot)
    while any(e >= 0 for e in slot_episode):
        active = np.array([e >= 0 for e in slot_episode])
        proto = next(o for o, a in zip(obs, active) if a)
        batch = np.stack([o if a else np.zeros_like(proto) for o, a in zip(obs, active)])
        actions = agent.act(batch, active)
        extras = getattr(agent, "step_extras", None) or {}
        for slot in np.flatnonzero(active):
            buf = buffers[slot]
            o2, r, term, trunc, info = envs[slot].step(to_env_action(actions[slot], envs[slot].action_space))
            buf["obs"].append(obs[slot])
            buf["actions"].append(actions[slot])
            buf["rewards"].append(r)
            buf["terminated"].append(term)
            buf["truncated"].append(trunc)
            for k, v in extras.items():
                buf["extras"].setdefault(k, []).append(v[slot])
            if buf["frames"]:
                buf["frames"].append(envs[slot].render())
            obs[slot] = o2
            if max_steps is not None and len(buf["actions"]) >= max_steps and not term:
                trunc = True
                buf["truncated"][-1] = True
            if term or trunc:
                e = slot_episode[slot]
                res = EpisodeResult(
                    index=e, seed=int(seeds[e]), obs=np.stack(buf["obs"]), actions=np.stack(buf["actions"]),
                    rewards=np.asarray(buf["rewards"], np.float32), terminated=np.asarray(buf["terminated"]),
                    truncated=np.asarray(buf["truncated"]), info=dict(info),
                    extras={k: np.stack(v) for k, v in buf["extras"].items()}, frames=buf["frames"],
                )
                results[e] = res
                if on_episode is not None:
                    on_episode(res)
                start(slot)
    for env in envs:
        env.close()
    return [r for r in results if r is not None]

"""The episode runner: seeded episodes over a few envs in lockstep, driven by an agent.

An agent is anything with ``reset(slot, seed)`` and ``act(obs, active) -> actions``. ``PolicyAgent``
wraps a policy (through the controller, so chunks always go through an executor), ``ExpertAgent`` wraps
one expert per env (``NoisyExpertAgent``: with DART noise injected). Mixtures and gates (DAgger) are
agents too; they may publish per-step extras
(``step_extras``: name -> (B, ...) array) that the runner stores with the episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol, Sequence

import gymnasium as gym
import numpy as np

from ilkit.envs.spaces import from_env_action, obs_at, stack_obs, to_env_action, zeros_like_obs  # noqa: F401  (re-exported)
from ilkit.execute.controller import Controller


class Agent(Protocol):
    def reset(self, slot: int, seed: int) -> None: ...

    def act(self, obs: np.ndarray, active: np.ndarray) -> np.ndarray: ...


class PolicyAgent:
    """A policy as an agent: one controller (history + executor per slot) batching all queries."""

    def __init__(self, policy, num_envs: int, execute: str | None = None, seed: int | None = None, delay: int = 0) -> None:
        self.controller = Controller(policy, num_envs=num_envs, execute=execute, seed=seed, delay=delay)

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
        rows = [from_env_action(self.experts[i].act(obs_at(obs, i)), self.space) if active[i] else None for i in range(len(active))]
        proto = next(r for r in rows if r is not None)
        return np.stack([r if r is not None else np.zeros_like(proto) for r in rows])


class NoisyExpertAgent:
    """Executes the expert's action plus seeded noise and records the clean action as the label (DART).

    Laskey et al. (2017): demonstrations collected under injected noise visit the states a slightly
    wrong learner will reach, labelled with the expert's correction from each of them. Box actions get
    Gaussian noise of std ``noise`` times the half-range of each dimension (then clipped to the space);
    discrete actions are replaced by a uniformly random one with probability ``noise``.
    """

    def __init__(self, expert: ExpertAgent, noise: float) -> None:
        self.expert, self.noise = expert, float(noise)
        self.experts = expert.experts
        self.rngs: list[np.random.Generator] = [np.random.default_rng(0) for _ in expert.experts]
        self.step_extras: dict[str, np.ndarray] = {}

    def reset(self, slot: int, seed: int) -> None:
        self.expert.reset(slot, seed)
        self.rngs[slot] = np.random.default_rng([seed, 11])  # the noise is seeded per episode

    def act(self, obs: np.ndarray, active: np.ndarray) -> np.ndarray:
        ea = self.expert.act(obs, active)
        space, out = self.expert.space, ea.copy()
        for i in np.flatnonzero(active):
            rng = self.rngs[i]
            if isinstance(space, gym.spaces.Discrete):
                if rng.uniform() < self.noise:
                    out[i] = rng.integers(space.n)
            else:
                low, high = space.low.astype(np.float64), space.high.astype(np.float64)
                half = np.where(np.isfinite(high - low), (high - low) / 2, 1.0)
                out[i] = np.clip(ea[i] + self.noise * half * rng.standard_normal(ea[i].shape), low, high)
        self.step_extras = {"expert_action": ea}
        return out


@dataclass
class EpisodeResult:
    """One finished episode: per-step arrays (T, ...) and its final info."""

    index: int
    seed: int
    obs: Any
    """(T, *obs_shape), or for dict observations a dict of (T, ...) arrays."""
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


class EpisodeBuffer:
    """Per-step records of one running episode; ``finish`` turns them into an EpisodeResult."""

    def __init__(self, index: int, seed: int, first_frame: np.ndarray | None = None) -> None:
        self.index, self.seed = index, seed
        self.obs: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.rewards: list[float] = []
        self.terminated: list[bool] = []
        self.truncated: list[bool] = []
        self.extras: dict[str, list] = {}
        self.frames: list[np.ndarray] = [] if first_frame is None else [first_frame]

    def __len__(self) -> int:
        return len(self.actions)

    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, terminated: bool, truncated: bool,
            extras: dict[str, np.ndarray], slot: int) -> None:
        """Records one step; ``extras`` holds the agent's (B, ...) arrays, of which row ``slot`` is ours."""
        self.obs.append(obs)
        self.actions.append(action)
        self.rewards.append(float(reward))
        self.terminated.append(bool(terminated))
        self.truncated.append(bool(truncated))
        for k, v in extras.items():
            self.extras.setdefault(k, []).append(v[slot])

    def finish(self, info: dict[str, Any], max_steps: int | None) -> EpisodeResult | None:
        """The finished episode, or None while it runs (``max_steps`` truncates it)."""
        if max_steps is not None and len(self) >= max_steps and not self.terminated[-1]:
            self.truncated[-1] = True
        if not (self.terminated[-1] or self.truncated[-1]):
            return None
        return EpisodeResult(
            index=self.index, seed=self.seed, obs=stack_obs(self.obs), actions=np.stack(self.actions),
            rewards=np.asarray(self.rewards, np.float32), terminated=np.asarray(self.terminated),
            truncated=np.asarray(self.truncated), info=dict(info),
            extras={k: np.stack(v) for k, v in self.extras.items()}, frames=self.frames,
        )


def stack_active(obs: Sequence[Any], active: np.ndarray) -> Any:
    """The (B, *obs_shape) batch an agent sees (per key for dict observations): idle slots get zeros."""
    proto = next(o for o, a in zip(obs, active) if a)
    return stack_obs([o if a else zeros_like_obs(proto) for o, a in zip(obs, active)])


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
    ``parallel=True`` steps each env in its own process (``ilkit.rollout.vector``) with the same
    results; ``make_agent`` then gets one main-process env repeated, to read properties from, not to step.
    """
    n = len(seeds)
    agent_seeds = list(agent_seeds) if agent_seeds is not None else [s + 10_000 for s in seeds]
    if parallel and n > 0:
        from ilkit.rollout.vector import run_episodes_parallel

        return run_episodes_parallel(make_env, make_agent, seeds, agent_seeds, num_envs, render_episodes, max_steps, on_episode)
    envs = [make_env() for _ in range(max(1, min(num_envs, n)))]
    agent = make_agent(envs)
    if not hasattr(agent, "act") and hasattr(agent, "predict_action_chunk"):
        # A bare policy: drive it through its executor rather than fail (or, worse, take chunk[0]).
        agent = PolicyAgent(agent, len(envs))
    slot_episode = [-1] * len(envs)  # episode index running in each slot
    obs = [None] * len(envs)
    buffers: list[EpisodeBuffer | None] = [None] * len(envs)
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
        buffers[slot] = EpisodeBuffer(e, int(seeds[e]), envs[slot].render() if e < render_episodes else None)

    for slot in range(len(envs)):
        start(slot)
    while any(e >= 0 for e in slot_episode):
        active = np.array([e >= 0 for e in slot_episode])
        actions = agent.act(stack_active(obs, active), active)
        extras = getattr(agent, "step_extras", None) or {}
        for slot in np.flatnonzero(active):
            buf = buffers[slot]
            o2, r, term, trunc, info = envs[slot].step(to_env_action(actions[slot], envs[slot].action_space))
            buf.add(obs[slot], actions[slot], r, term, trunc, extras, slot)
            if buf.frames:
                buf.frames.append(envs[slot].render())
            obs[slot] = o2
            res = buf.finish(info, max_steps)
            if res is not None:
                results[res.index] = res
                if on_episode is not None:
                    on_episode(res)
                start(slot)
    for env in envs:
        env.close()
    return [r for r in results if r is not None]

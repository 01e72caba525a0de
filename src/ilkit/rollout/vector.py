"""The parallel path of the episode runner: one worker process per env (Gymnasium ``AsyncVectorEnv``).

Why ``AsyncVectorEnv`` with autoreset disabled rather than its usual autoreset: the runner decides when
each slot starts its next episode and with which seed (``reset(seed=..., options={"reset_mask": m})``
resets only the finished slots). Two things the vector env does not do are added by a small wrapper
around each sub-env, ``_Slot``:

- a slot with nothing left to run is *idle*: the vector env steps every sub-env in lockstep, and an idle
  slot answers that step without touching its env (stepping an env past its end is undefined; Meta-World
  raises);
- a slot *recording* a video renders after every reset and step inside its worker and sends the frame
  back in ``info``, so MuJoCo's slow software rendering runs in parallel too.

Slots are filled and refilled in the same order as the in-process runner, and the agent sees the same
batches, so results equal the serial runner's for the same seeds. Agents (experts, policies) act in the
main process, from observations.
"""

from __future__ import annotations

import multiprocessing
from typing import TYPE_CHECKING, Any, Callable, Sequence

import gymnasium as gym
import numpy as np

from ilkit.envs.spaces import obs_at

if TYPE_CHECKING:
    from ilkit.rollout.runner import Agent, EpisodeResult

FRAME = "ilkit_frame"


class _Slot(gym.Wrapper):
    """A sub-env that can be idle (ignores steps) and can render into ``info`` after each call."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.ilkit_idle = False
        self.ilkit_record = False
        self._last: tuple | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._last = (obs, 0.0, False, False, {})
        return obs, self._with_frame(info)

    def step(self, action: Any) -> tuple:
        if self.ilkit_idle:
            return self._last
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._last = (obs, 0.0, False, False, {})
        return obs, reward, terminated, truncated, self._with_frame(info)

    def _with_frame(self, info: dict) -> dict:
        return {**info, FRAME: self.env.render()} if self.ilkit_record else info


def _slot_env(make_env: Callable[[], gym.Env]) -> gym.Env:
    return _Slot(make_env())


def _unbatch(infos: dict[str, Any], i: int) -> dict[str, Any]:
    """Env ``i``'s own info from a vector env's batched info (keys with their ``_key`` masks)."""
    out: dict[str, Any] = {}
    for key, value in infos.items():
        if key.startswith("_") or not infos.get(f"_{key}", np.zeros(i + 1, bool))[i]:
            continue
        if isinstance(value, dict):
            out[key] = _unbatch(value, i)
        else:
            v = value[i]
            out[key] = v.item() if isinstance(v, np.generic) else v
    return out


def _context() -> str | None:
    # fork starts workers in milliseconds and accepts any env constructor (closures included); the workers
    # never touch torch, so forking a process that has used it is safe.
    return "fork" if "fork" in multiprocessing.get_all_start_methods() else None


def run_episodes_parallel(
    make_env: Callable[[], gym.Env],
    make_agent: Callable[[list[gym.Env]], "Agent"],
    seeds: Sequence[int],
    agent_seeds: Sequence[int],
    num_envs: int,
    render_episodes: int,
    max_steps: int | None,
    on_episode: Callable[["EpisodeResult"], None] | None,
) -> list["EpisodeResult"]:
    """``run_episodes`` with each env in its own process; see the module docstring."""
    from ilkit.rollout.runner import EpisodeBuffer, EpisodeResult, stack_active, to_env_action

    n = len(seeds)
    width = max(1, min(num_envs, n))
    probe = make_env()  # agents bind to env properties (spaces, task); they never step it
    agent = make_agent([probe] * width)
    space = probe.action_space
    vec = gym.vector.AsyncVectorEnv([lambda: _slot_env(make_env)] * width, shared_memory=False, context=_context(),
                                    autoreset_mode=gym.vector.AutoresetMode.DISABLED)
    slot_episode = [-1] * width
    buffers: list[EpisodeBuffer | None] = [None] * width
    results: list[EpisodeResult | None] = [None] * n
    obs: list[Any] = [None] * width
    next_episode = 0
    idle = [False] * width
    record = [False] * width

    def set_flags(name: str, flags: list[bool], new: list[bool]) -> None:
        if new != flags:
            vec.set_attr(name, list(new))
            flags[:] = new

    def refill(slots: list[int]) -> None:
        """Starts the next episodes in ``slots`` (ascending, as the in-process runner does)."""
        nonlocal next_episode
        reset_mask = np.zeros(width, bool)
        slot_seeds: list[int | None] = [None] * width
        new_idle, new_record = list(idle), list(record)
        for slot in slots:
            if next_episode >= n:
                slot_episode[slot] = -1
                new_idle[slot] = True
                continue
            e = next_episode
            next_episode += 1
            slot_episode[slot] = e
            reset_mask[slot] = True
            slot_seeds[slot] = int(seeds[e])
            new_record[slot] = e < render_episodes
            agent.reset(slot, int(agent_seeds[e]))
        set_flags("ilkit_idle", idle, new_idle)
        set_flags("ilkit_record", record, new_record)
        if not reset_mask.any():
            return
        batch_obs, infos = vec.reset(seed=slot_seeds, options={"reset_mask": reset_mask})
        for slot in np.flatnonzero(reset_mask):
            obs[slot] = obs_at(batch_obs, slot)
            info = _unbatch(infos, slot)
            buffers[slot] = EpisodeBuffer(slot_episode[slot], int(seeds[slot_episode[slot]]), info.get(FRAME))

    try:
        refill(list(range(width)))
        while any(e >= 0 for e in slot_episode):
            active = np.array([e >= 0 for e in slot_episode])
            actions = agent.act(stack_active(obs, active), active)
            extras = getattr(agent, "step_extras", None) or {}
            env_actions = [to_env_action(actions[s], space) if active[s] else space.sample() for s in range(width)]
            if isinstance(space, gym.spaces.Discrete):
                stacked = np.array(env_actions, dtype=np.int64)
            else:
                stacked = np.stack(env_actions).astype(space.dtype)
            next_obs, rewards, terms, truncs, infos = vec.step(stacked)
            finished: list[int] = []
            for slot in np.flatnonzero(active):
                buf = buffers[slot]
                info = _unbatch(infos, slot)
                term, trunc = bool(terms[slot]), bool(truncs[slot])
                buf.add(obs[slot], actions[slot], float(rewards[slot]), term, trunc, extras, slot)
                if FRAME in info:
                    buf.frames.append(info.pop(FRAME))
                obs[slot] = obs_at(next_obs, slot)
                res = buf.finish(info, max_steps)
                if res is not None:
                    results[res.index] = res
                    if on_episode is not None:
                        on_episode(res)
                    finished.append(int(slot))
            if finished:
                refill(finished)
    finally:
        vec.close()
        probe.close()
    return [r for r in results if r is not None]

"""``lunarlander`` (Discrete(4)) and ``lunarlander-continuous`` (Box(2)): Gymnasium's LunarLander-v3.

Success is defined by the return, as Gymnasium defines "solved": an episode succeeds when its return
reaches ``SOLVED_RETURN`` (200). ``info["is_success"]`` is set on every step from the return so far, so
it is final on the last step (terminated: landed or crashed; truncated: 1000 steps).
The expert is Gymnasium's ``heuristic`` controller, which reads only the observation.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.envs.optional import require

SOLVED_RETURN = 200.0


class LunarLanderEnv(gym.Wrapper):
    """LunarLander with ``info['is_success']`` = (return so far >= 200) and float32 observations."""

    def __init__(self, continuous: bool = False, render_mode: str | None = None, **kwargs: Any) -> None:
        name = "lunarlander-continuous" if continuous else "lunarlander"
        require("Box2D", "box2d", name)
        super().__init__(gym.make("LunarLander-v3", continuous=bool(continuous), render_mode=render_mode, **kwargs))
        self.continuous = bool(continuous)
        self._return = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._return = 0.0
        return np.asarray(obs, np.float32), {**info, "is_success": False}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        info = {**info, "is_success": self._return >= SOLVED_RETURN, "return": self._return}
        return np.asarray(obs, np.float32), float(reward), bool(terminated), bool(truncated), info


def make_lunarlander(continuous: bool = False, render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """Builds the adapter (``kwargs`` go to Gymnasium's LunarLander, e.g. ``enable_wind=True``)."""
    return LunarLanderEnv(continuous=continuous, render_mode=render_mode, **kwargs)


class LunarLanderExpert:
    """Gymnasium's ``heuristic`` lander controller (deterministic, from the observation only)."""

    kind = "scripted"
    interface = "scripted"

    def __init__(self, env: gym.Env) -> None:
        self.continuous = bool(env.get_wrapper_attr("continuous"))
        self.name = "lunarlander-heuristic" + ("-continuous" if self.continuous else "")
        # heuristic(env, s) reads only env.unwrapped.continuous: give it that and nothing else.
        self._shim = SimpleNamespace(unwrapped=SimpleNamespace(continuous=self.continuous))
        self._heuristic = require("gymnasium.envs.box2d.lunar_lander", "box2d", "lunarlander").heuristic

    def reset(self, *, seed: int | None = None) -> None:
        pass

    def act(self, obs: np.ndarray) -> Any:
        action = self._heuristic(self._shim, np.asarray(obs, dtype=np.float64))
        return np.asarray(action, np.float32) if self.continuous else int(action)

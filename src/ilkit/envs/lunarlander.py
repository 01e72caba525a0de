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

from ilkit.envs.adapter import Adapter
from ilkit.envs.optional import require
from ilkit.errors import IlkitError

SOLVED_RETURN = 200.0


class LunarLanderEnv(Adapter):
    """LunarLander with ``info['is_success']`` = (return so far >= 200) and float32 observations."""

    gym_id = "ilkit/LunarLander-v0"

    def __init__(self, continuous: bool = False, render_mode: str | None = None, **kwargs: Any) -> None:
        name = "lunarlander-continuous" if continuous else "lunarlander"
        require("Box2D", "box2d", name)
        super().__init__(gym.make("LunarLander-v3", continuous=bool(continuous), render_mode=render_mode, **kwargs),
                         continuous=continuous, render_mode=render_mode, **kwargs)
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

    def action_scores(self, obs: np.ndarray) -> np.ndarray:
        """The discrete heuristic's preference for each choice (noop, left, main, right); ``act`` is the argmax.

        The heuristic computes an attitude and a hover correction, then fires the main engine when the
        hover correction exceeds both the attitude correction's size and 0.05, else a side engine when
        the attitude correction exceeds 0.05, else nothing. That is the argmax of (0.05, angle_todo,
        hover_todo, -angle_todo), so ``scores[a_expert] - scores[a]`` says how much weaker the reason
        for choice ``a`` is (``--gate-deviation regret``). The formula is Gymnasium's ``heuristic``;
        a test checks that the argmax matches it."""
        if self.continuous:
            raise IlkitError("action_scores: lunarlander-continuous has Box actions, not choices to score")
        s = np.asarray(obs, dtype=np.float64).reshape(-1)
        angle_targ = float(np.clip(s[0] * 0.5 + s[2] * 1.0, -0.4, 0.4))
        angle_todo = (angle_targ - s[4]) * 0.5 - s[5] * 1.0
        hover_todo = (0.55 * abs(s[0]) - s[1]) * 0.5 - s[3] * 0.5
        if s[6] or s[7]:  # legs have contact: only slow the fall
            angle_todo, hover_todo = 0.0, -s[3] * 0.5
        return np.array([0.05, angle_todo, hover_todo, -angle_todo])

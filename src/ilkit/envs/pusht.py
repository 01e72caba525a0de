"""``pusht``: gym-pusht's PushT with state observations (float32).

Observation (5): agent x, y, block x, y, block angle (pixels of a 512 x 512 table, radians).
Action (2): the agent's target position in [0, 512]^2 (a PD controller drives the agent there).
``info["is_success"]`` is gym-pusht's: coverage of the goal region above 95%, which also ends the
episode; ``info["coverage"]`` is that fraction. The step limit is 300 (10 Hz).

The scripted expert (``ilkit.envs.pusht_expert.PushTExpert``) plans pushes on a copy of the simulator;
it reads the bound env's exact state, so it is built for one env (as every expert here is).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.envs.optional import require
from ilkit.errors import IlkitError

RENDER_SIZE = 256


class PushTEnv(gym.Wrapper):
    """gym-pusht's PushT-v0 (obs_type="state") with float32 observations and ``coverage`` from the first step."""

    def __init__(self, render_mode: str | None = None, size: int = RENDER_SIZE, **kwargs: Any) -> None:
        require("gym_pusht", "pusht", "pusht")
        if size < 96:  # gym-pusht draws the action marker with thickness size/96, which must be >= 1
            raise IlkitError(f"pusht: size must be >= 96 pixels, got {size}")
        env = gym.make("gym_pusht/PushT-v0", obs_type="state", render_mode=render_mode,
                       visualization_width=size, visualization_height=size, disable_env_checker=True, **kwargs)
        super().__init__(env)
        space = env.observation_space
        self.observation_space = gym.spaces.Box(space.low.astype(np.float32), space.high.astype(np.float32), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        return np.asarray(obs, np.float32), {**info, "is_success": False, "coverage": float(self.env.unwrapped._get_coverage())}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(action, np.float64))
        info = {**info, "is_success": bool(info["is_success"]), "coverage": float(info["coverage"])}
        return np.asarray(obs, np.float32), float(reward), bool(terminated), bool(truncated), info


def make_pusht(render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """Builds the adapter (``kwargs`` go to gym-pusht, e.g. ``damping=0.1``)."""
    return PushTEnv(render_mode=render_mode, **kwargs)

"""``pusht``: gym-pusht's PushT with state observations (float32), or pixels.

Observation (5): agent x, y, block x, y, block angle (pixels of a 512 x 512 table, radians).
With ``obs="pixels"`` (``ilkit.envs.spaces``) it is gym-pusht's ``pixels_agent_pos`` as a dict: ``state``
(float32, 2) = the agent's position (its proprioception), ``image`` (``image_size`` square, default 96,
uint8) = the table from above as gym-pusht draws it (no action marker). The block comes from the image only;
``state_observation()`` gives the (5,) state observation for an expert.
Action (2): the agent's target position in [0, 512]^2 (a PD controller drives the agent there).
``info["is_success"]`` is gym-pusht's: coverage of the goal region above 95%, which also ends the
episode; ``info["coverage"]`` is that fraction. The step limit is 300 (10 Hz). ``render()`` draws
``size`` x ``size`` frames (with the action marker) whatever ``obs`` is. ``person="hand"`` draws a
kinesthetic demonstrator's hand and arm holding the pusher into the image, ``person="mask"`` masks that
region (``ilkit.envs.render.person_view``).

The scripted expert (``ilkit.envs.pusht_expert.PushTExpert``) plans pushes on a copy of the simulator;
it reads the bound env's exact state, so it is built for one env (as every expert here is).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.envs.adapter import Adapter
from ilkit.envs.optional import require
from ilkit.envs.render import PERSON_MODES, person_view
from ilkit.envs.spaces import IMAGE, STATE, check_last_obs, check_obs_type, pixel_space
from ilkit.errors import IlkitError

RENDER_SIZE = 256
IMAGE_SIZE = 96  # gym-pusht's own observation size (diffusion policy's PushT image task)


class PushTEnv(Adapter):
    """gym-pusht's PushT-v0 with float32 observations (``obs="state"``) or pixel dicts (``obs="pixels"``), and
    ``coverage`` from the first step."""

    gym_id = "ilkit/PushT-v0"

    def __init__(self, render_mode: str | None = None, size: int = RENDER_SIZE, obs: str = "state",
                 image_size: int = IMAGE_SIZE, person: str = "none", **kwargs: Any) -> None:
        require("gym_pusht", "pusht", "pusht")
        check_obs_type(obs)
        if person not in PERSON_MODES or (person != "none" and obs != "pixels"):
            raise IlkitError(f"pusht: person must be one of {', '.join(PERSON_MODES)} (all but none need obs=pixels), "
                             f"got person={person!r} with obs={obs!r}")
        self.person = person
        if size < 96:  # gym-pusht draws the action marker with thickness size/96, which must be >= 1
            raise IlkitError(f"pusht: size must be >= 96 pixels, got {size}")
        self.pixels = obs == "pixels"
        if self.pixels and not 16 <= image_size <= 512:
            raise IlkitError(f"pusht: image_size must be in [16, 512] pixels, got {image_size}")
        if self.pixels and render_mode not in (None, "rgb_array"):
            raise IlkitError(f"pusht: obs=pixels draws its images offscreen: use render_mode rgb_array or none, "
                             f"not {render_mode!r}")
        # gym-pusht draws pixel observations only in its rgb_array mode; render() still follows render_mode.
        env = gym.make("gym_pusht/PushT-v0", obs_type="pixels_agent_pos" if self.pixels else "state",
                       render_mode="rgb_array" if self.pixels else render_mode, visualization_width=size,
                       visualization_height=size, observation_width=image_size, observation_height=image_size,
                       disable_env_checker=True, **kwargs)
        super().__init__(env, render_mode=render_mode, size=size, obs=obs, image_size=image_size, person=person, **kwargs)
        self._render_mode = render_mode
        if self.pixels:  # pixel observations are drawn offscreen: no window
            self.metadata = {**env.metadata, "render_modes": ["rgb_array"]}
        space = env.observation_space
        if self.pixels:
            self.observation_space = pixel_space(space["agent_pos"], image_size, image_size)
        else:
            self.observation_space = gym.spaces.Box(space.low.astype(np.float32), space.high.astype(np.float32),
                                                    dtype=np.float32)
        self._last_obs: dict[str, np.ndarray] | None = None

    @property
    def render_mode(self) -> str | None:
        return self._render_mode

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        obs, info = self.env.reset(seed=seed, options=options)
        return self._observe(obs), {**info, "is_success": False, "coverage": float(self.env.unwrapped._get_coverage())}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(action, np.float64))
        info = {**info, "is_success": bool(info["is_success"]), "coverage": float(info["coverage"])}
        return self._observe(obs), float(reward), bool(terminated), bool(truncated), info

    def render(self) -> np.ndarray | None:
        return None if self.pixels and self._render_mode is None else self.env.render()

    def state_observation(self, seen: Any = None) -> np.ndarray:
        """The (5,) observation ``obs="state"`` gives now, whatever ``obs`` is (for an expert). ``seen``: the
        pixel observation the caller acts on; an IlkitError if it is not this env's last one."""
        if self.pixels:
            check_last_obs(self._last_obs, seen, "pusht")
        base = self.env.unwrapped
        return np.array([*base.agent.position, *base.block.position, base.block.angle % (2 * np.pi)], np.float32)

    def _observe(self, obs: Any) -> Any:
        if not self.pixels:
            return np.asarray(obs, np.float32)
        space = self.observation_space[STATE]
        state = np.clip(np.asarray(obs["agent_pos"], np.float32), space.low, space.high)
        image = np.ascontiguousarray(obs["pixels"], dtype=np.uint8)
        if self.person != "none":  # the demonstrator's hand holds the pusher (kinesthetic teaching)
            h, w = image.shape[:2]
            u, v = (np.asarray(self.env.unwrapped.agent.position, np.float64) + 0.5) * (w / 512, h / 512) - 0.5
            image = person_view(image, float(u), float(v), self.person)
        self._last_obs = {STATE: state, IMAGE: image}
        return dict(self._last_obs)


def make_pusht(render_mode: str | None = None, **kwargs: Any) -> gym.Env:
    """Builds the adapter (``kwargs`` go to gym-pusht, e.g. ``damping=0.1``)."""
    return PushTEnv(render_mode=render_mode, **kwargs)

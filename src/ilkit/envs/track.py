"""``ilkit/Track-v0``: follow a long winding road; the env where compounding error is measured.

The road's centre line x_c(t) bends left and right (a sum of sinusoids with per-episode phases and
amplitudes). The car moves one step along the road per env step; the action is its lateral velocity::

    x[t+1] = x[t] + DT * (clip(a[t], -1, 1) + noise * xi[t])    e[t] = x[t] - x_c(t)   (lateral error)

``noise`` (default 0) is the standard deviation of a seeded Gaussian actuation error xi[t] ~ N(0, 1):
the controlled per-step error of whoever drives. ``ilkit bench compounding`` records the expert's
demonstrations with ``noise=0`` (the expert never errs, as in the theory) and deploys learners with
``noise > 0``, so every learner makes the same per-step error and only its reaction to it differs.

Observation (float32, 2): lateral error e[t], road slope c(t) = (x_c(t+1) - x_c(t)) / DT.
With ``obs="pixels"`` (``ilkit.envs.spaces``) it is a dict: ``state`` (float32, 1) = the car's forward
speed along the road in steps per second (``1 / DT``, constant: the one thing the car knows of itself that
is not its last action), and ``image`` (``image_size`` square, uint8) = the road from above, seen by a
camera riding with the car (``ilkit.envs.render.TrackPainter``): one row a step with the road ahead up the
picture, ``HALF_VIEW`` to each side, the lane (``LANE`` wide to each side of the centre line) moving under
a car drawn at a fixed pixel. Centred on the car because the road is ``horizon`` steps long (no fixed view
shows it at a useful scale) and because e and c are what the car must read, both relative to itself. The
lateral velocity is left out of ``state`` on purpose: it is the previous action, and handing a learner its
previous action lets it copy it instead of reading the road. The scripted expert reads the full state from
its env (``state_observation``).
Reward: -e[t+1]^2 per step (the tracking cost); the episode lasts exactly ``horizon`` steps (truncated),
and succeeds when |e| stayed within the lane (``LANE``) the whole way.

Why compounding shows up here: the expert is exact, starts on the centre line and stays on it, so
every state it demonstrates has e = 0. A learner trained on those states learns the feed-forward
part (a = c) with some per-step error eps (a finite network fitted on finite data), but has never
seen e != 0: nothing taught it to steer back (ilkit's normalizer keeps a dimension its data never
varies as a constant, so BC does not read e at all). Its errors add up, e grows with t, and the
total cost grows faster than T. A learner trained on its own states (DAgger) is shown the correction
-K e and keeps e bounded, so its cost grows like T. With ``noise > 0`` the picture is the textbook
one: a learner that does not steer back lets e do a random walk (cost ~ T^2 sigma^2), one that does
keeps e stationary (cost ~ T sigma^2). (Noisy demonstrations or random start offsets would show BC
some corrections; that is the DART remedy, ``ilkit collect --action-noise``, deliberately not used
by the compounding bench.)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ilkit.envs.experts import expert_state
from ilkit.envs.render import TrackPainter
from ilkit.envs.spaces import IMAGE, STATE, check_last_obs, check_obs_type, pixel_space

DT = 0.1
LANE = 0.5  # half width of the lane counted as success
FREQS = np.array([0.3, 0.7, 1.3])  # rad/s of the road's bends
AMPS = np.array([0.8, 0.35, 0.15])  # max slope sum(A * w) = 0.68 < 1: the expert can always follow
GAIN = 5.0  # expert feedback gain: halves the lateral error every step
IMAGE_SIZE = 64  # side of obs="pixels" images: a step a row, 10.7 pixels per lateral unit
HALF_VIEW = 3.0  # lateral reach of the image to each side of the car (a learner 2.5 off the centre still sees the lane)
CAR_RADIUS = 0.15  # as drawn in images (the track car has no size otherwise)


class TrackEnv(gym.Env):
    """A road of ``horizon`` steps; see the module docstring."""

    metadata = {"render_modes": [], "render_fps": int(1 / DT)}

    def __init__(self, render_mode: str | None = None, horizon: int = 200, noise: float = 0.0, obs: str = "state",
                 image_size: int = IMAGE_SIZE) -> None:
        check_obs_type(obs)
        if not 16 <= image_size <= 512:
            raise ValueError(f"image_size must be in [16, 512] pixels, got {image_size}")
        if render_mode is not None:
            raise ValueError("ilkit/Track-v0 has no render modes")
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1, got {horizon}")
        if not noise >= 0:
            raise ValueError(f"noise must be >= 0, got {noise}")
        self.horizon = int(horizon)
        self.noise = float(noise)
        high = np.array([10.0, 2.0], np.float32)
        self.state_space = spaces.Box(-high, high, dtype=np.float32)
        """The space of ``state_observation()`` (the observation with ``obs="state"``)."""
        self.observation_space: spaces.Space = self.state_space
        self._painter: TrackPainter | None = None
        if obs == "pixels":
            self._painter = TrackPainter(int(image_size), LANE, HALF_VIEW)
            speed = spaces.Box(np.zeros(1, np.float32), np.full(1, 2 / DT, np.float32))
            self.observation_space = pixel_space(speed, *self._painter.shape)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._phase = np.zeros(3)
        self._amp = AMPS.copy()
        self._x = 0.0
        self._t = 0
        self._max_err = 0.0
        self._last_obs: dict[str, np.ndarray] | None = None

    def centre(self, t: float) -> float:
        """Road centre x_c at step t."""
        return float(np.sum(self._amp * np.sin(FREQS * t * DT + self._phase)))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        rng = self.np_random
        self._phase = rng.uniform(0, 2 * np.pi, size=3)
        self._amp = AMPS * rng.uniform(0.6, 1.0, size=3)
        self._t = 0
        self._x = self.centre(0)
        self._max_err = 0.0
        return self._obs(), {"lateral_error": 0.0}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1.0, 1.0))
        if self.noise > 0:
            a += self.noise * float(self.np_random.standard_normal())
        self._x = float(np.clip(self._x + DT * a, -8.0, 8.0))
        self._t += 1
        err = self._x - self.centre(self._t)
        self._max_err = max(self._max_err, abs(err))
        truncated = self._t >= self.horizon
        info = {"lateral_error": err, "cost": err * err}
        if truncated:
            info["is_success"] = bool(self._max_err <= LANE)
        return self._obs(), -err * err, False, truncated, info

    def state_observation(self, seen: Any = None) -> np.ndarray:
        """The (2,) observation ``obs="state"`` gives now, whatever ``obs`` is: what a scripted expert reads.

        ``seen``: the pixel observation the caller acts on; an IlkitError if it is not the one this env
        returned last (the caller holds another env's observation)."""
        if self._painter is not None:
            check_last_obs(self._last_obs, seen, "track")
        xc = self.centre(self._t)
        slope = (self.centre(self._t + 1) - xc) / DT
        return np.array([self._x - xc, slope], np.float32)

    def _obs(self) -> np.ndarray | dict[str, np.ndarray]:
        if self._painter is None:
            return self.state_observation()
        t = self._t + self._painter.steps[:, None]  # (H, 1) the step each row shows
        centres = np.sum(self._amp * np.sin(FREQS * t * DT + self._phase), axis=1)  # (H,) as centre(t)
        image = self._painter.paint(centres - self._x, CAR_RADIUS)
        self._last_obs = {STATE: np.array([1.0 / DT], np.float32), IMAGE: image}  # one step of road a step
        return dict(self._last_obs)


class TrackExpert:
    """Feedback controller: a = c - GAIN * (x - x_c), i.e. feed-forward on the slope plus a correction."""

    name = "track-scripted"
    kind = "scripted"
    interface = "scripted"

    def __init__(self, env: Any = None, gain: float = GAIN) -> None:
        self.env = env
        self.gain = gain

    def reset(self, *, seed: int | None = None) -> None:
        pass

    def act(self, obs: Any) -> np.ndarray:
        """The action at ``obs`` (a state observation, or a pixel one of the env this expert is bound to)."""
        err, slope = (float(v) for v in expert_state(self.env, obs).reshape(-1)[:2])
        return np.array([np.clip(slope - self.gain * err, -1.0, 1.0)], np.float32)

"""``ilkit/Fork-v0``: the canonical multimodal example.

A car drives forward (+y) along a straight road toward a goal line. An obstacle sits in the middle of
the road ahead. Passing left and passing right are both valid; driving straight (the average of the
two) is a crash. A policy that regresses the mean of a bimodal expert fails here on purpose.

    y = length   ======== goal ========
                 |         .         |
                 |        (O)        |     O: obstacle (radius 0.5)
                 |         .         |
    y = 0        |         ^         |     ^: car, heading 0 = straight ahead
               x=-2        0        x=+2

Observation (float32, 6): x, y, heading (rad), speed, obstacle x - car x, obstacle y - car y.
With ``obs="pixels"`` (``ilkit.envs.spaces``) it is a dict instead: ``state`` (float32, 2) = heading, speed
(what the car knows of itself), and ``image`` (``image_size`` x about 0.45 ``image_size`` x 3, uint8) = the
whole road from above (``ilkit.envs.render.ForkPainter``): road, goal line, obstacle, car and a dot ahead of
the car for its heading; no trail (the picture shows the present only). The view is fixed, not centred on
the car: the decision reads where the obstacle is relative to the car *and* to the road's edges, which a
fixed view shows at once (a car-centred one would have to span most of the road anyway to keep the obstacle
in view from the start). The position and the obstacle come from the image only; the scripted expert reads
the full state from its env (``state_observation``). ``person="hand"`` draws a kinesthetic demonstrator's
hand and arm holding the car into the image, ``person="mask"`` masks that region
(``ilkit.envs.render.person_view``).
Action: steering in [-1, 1] (angular velocity = steering * max_turn). ``ForkDiscrete-v0`` bins it.
Episode ends on collision or leaving the road (failure), on crossing the goal line (success,
``info["is_success"]``), or after ``max_steps`` (truncated).

Two optional disturbances, each the probability that an episode gets one (``info["perturbation"]``
names it once it has happened):

- ``gust``: a lateral push of ``GUST_SIZE`` back toward the obstacle's line, landing once the car is
  ``GUST_AT`` to one side of that line, still before the obstacle. The start is nearer the line than
  that, so the gust lands only after the car has committed to a side (the scripted expert swerves at
  ``ForkExpert.DECIDE``), a few steps into the swerve, in the middle of whatever chunk a policy is
  executing then; it never pushes the car across the line (the push is smaller than the offset). A
  closed-loop driver sees it and steers around; an open-loop chunk planned before it keeps its old
  course, shifted toward the obstacle.
- ``perturb``: at a random step 15-35 (before the decision), a lateral push of the car or a moved
  obstacle (0.4-0.7 either way). It changes the state the decision is taken from, so it also measures
  how a policy copes off the demos' distribution, not only how an executor reacts.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ilkit.envs.render import PERSON_MODES, ForkPainter, person_view
from ilkit.envs.spaces import IMAGE, STATE, check_last_obs, check_obs_type, pixel_space

ROAD_HALF_WIDTH = 2.0
LENGTH = 10.0
OBSTACLE_RADIUS = 0.5
CAR_RADIUS = 0.15
SPEED = 1.0
DT = 0.1
MAX_TURN = 1.5  # rad/s at |steering| = 1
MAX_STEPS = 200
GUST_AT = (0.5, 0.6)  # lateral offset from the obstacle's line at which a gust lands (drawn per episode)
GUST_SIZE = (0.4, 0.5)  # lateral push back toward that line (drawn per episode)
IMAGE_SIZE = 96  # height of obs="pixels" images (96 x 44): the car is then 2.6 pixels across


class ForkEnv(gym.Env):
    """Continuous-steering fork road. ``gust`` and ``perturb`` are probabilities of one disturbance (see above)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(1 / DT)}

    def __init__(self, render_mode: str | None = None, perturb: float = 0.0, max_steps: int = MAX_STEPS,
                 gust: float = 0.0, obs: str = "state", image_size: int = IMAGE_SIZE, person: str = "none") -> None:
        check_obs_type(obs)
        if person not in PERSON_MODES or (person != "none" and obs != "pixels"):
            raise ValueError(f"person must be one of {', '.join(PERSON_MODES)} (all but none need obs=pixels), "
                             f"got person={person!r} with obs={obs!r}")
        self.person = person
        if not 32 <= image_size <= 512:
            raise ValueError(f"image_size must be in [32, 512] pixels, got {image_size}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        for name, v in (("perturb", perturb), ("gust", gust)):
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {v}")
        self.render_mode = render_mode
        self.perturb = float(perturb)
        self.gust = float(gust)
        self.max_steps = int(max_steps)
        high = np.array([ROAD_HALF_WIDTH + 1, LENGTH + 2, np.pi, 2 * SPEED, 2 * ROAD_HALF_WIDTH + 2, LENGTH + 2], np.float32)
        self.state_space = spaces.Box(-high, high, dtype=np.float32)
        """The space of ``state_observation()`` (the observation with ``obs="state"``)."""
        self.observation_space: spaces.Space = self.state_space
        self._painter: ForkPainter | None = None
        if obs == "pixels":
            self._painter = ForkPainter(int(image_size), ROAD_HALF_WIDTH, LENGTH)
            proprio = spaces.Box(np.array([-np.pi, 0.0], np.float32), np.array([np.pi, 2 * SPEED], np.float32))
            self.observation_space = pixel_space(proprio, *self._painter.shape)
        self._last_obs: dict[str, np.ndarray] | None = None
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._state = np.zeros(3)  # x, y, heading
        self._obstacle = np.zeros(2)
        self._steps = 0
        self._trail: list[tuple[float, float]] = []
        self._passed_side: str | None = None
        self._perturb_step = -1
        self._perturbation: str | None = None
        self._gust_at: float | None = None
        self._gust_size = 0.0

    # ---- gymnasium API ------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        super().reset(seed=seed)
        rng = self.np_random
        self._state = np.array([rng.uniform(-0.1, 0.1), 0.0, rng.uniform(-0.05, 0.05)])
        self._obstacle = np.array([rng.uniform(-0.15, 0.15), rng.uniform(4.5, 5.5)])
        self._steps = 0
        self._trail = [(self._state[0], self._state[1])]
        self._passed_side = None
        self._perturbation = None
        happens = rng.uniform() < self.perturb
        # The disturbance hits while the car is committing to a side, where open-loop chunks hurt most.
        self._perturb_step = int(rng.integers(15, 35)) if happens else -1
        self._perturb_kind = "push" if rng.uniform() < 0.5 else "obstacle"
        self._perturb_size = rng.choice([-1.0, 1.0]) * rng.uniform(0.4, 0.7)
        self._gust_at = None
        if self.gust > 0:  # drawn only when asked, so gust=0 leaves every other draw as it was
            hits = rng.uniform() < self.gust
            at, size = rng.uniform(*GUST_AT), rng.uniform(*GUST_SIZE)
            self._gust_at, self._gust_size = (at, size) if hits else (None, 0.0)
        return self._obs(), self._info(False, False, False)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        steer = float(np.clip(self._steering(action), -1.0, 1.0))
        x, y, th = self._state
        th = th + steer * MAX_TURN * DT
        th = (th + np.pi) % (2 * np.pi) - np.pi
        x, y = x + SPEED * np.sin(th) * DT, y + SPEED * np.cos(th) * DT
        prev_y = self._state[1]
        self._state = np.array([x, y, th])
        self._steps += 1
        if self._steps == self._perturb_step:
            self._apply_perturbation()
            x, y, th = self._state
        if self._gust_at is not None and y < self._obstacle[1] and abs(x - self._obstacle[0]) >= self._gust_at:
            self._state[0] += self._gust_size * np.sign(self._obstacle[0] - x)  # toward the obstacle's line
            self._gust_at, self._perturbation = None, "gust"
            x, y, th = self._state
        if self._passed_side is None and prev_y < self._obstacle[1] <= y:
            self._passed_side = "left" if x < self._obstacle[0] else "right"
        self._trail.append((x, y))
        collision = bool(np.hypot(x - self._obstacle[0], y - self._obstacle[1]) < OBSTACLE_RADIUS + CAR_RADIUS)
        off_road = bool(abs(x) > ROAD_HALF_WIDTH - CAR_RADIUS)
        success = bool(y >= LENGTH and not collision and not off_road)
        reward = (y - prev_y) / LENGTH + (1.0 if success else 0.0) - (1.0 if collision or off_road else 0.0)
        terminated = collision or off_road or success
        truncated = (not terminated) and self._steps >= self.max_steps
        return self._obs(), float(reward), terminated, truncated, self._info(success, collision, off_road)

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from ilkit.envs.render import draw_fork

        return draw_fork(self._state, self._obstacle, self._trail, ROAD_HALF_WIDTH, LENGTH, OBSTACLE_RADIUS, CAR_RADIUS)

    # ---- helpers ------------------------------------------------------------------------------------
    def _steering(self, action: Any) -> float:
        return float(np.asarray(action, dtype=np.float64).reshape(-1)[0])

    def _apply_perturbation(self) -> None:
        if self._perturb_kind == "push":
            self._state[0] += self._perturb_size
        else:
            self._obstacle[0] += self._perturb_size
        self._perturbation = self._perturb_kind

    def state_observation(self, seen: Any = None) -> np.ndarray:
        """The (6,) observation ``obs="state"`` gives now, whatever ``obs`` is: what a scripted expert reads.

        ``seen``: the pixel observation the caller acts on; an IlkitError if it is not the one this env
        returned last (the caller holds another env's observation)."""
        if self._painter is not None:
            check_last_obs(self._last_obs, seen, "fork")
        x, y, th = self._state
        obs = np.array([x, y, th, SPEED, self._obstacle[0] - x, self._obstacle[1] - y], np.float32)
        return np.clip(obs, self.state_space.low, self.state_space.high)

    def _obs(self) -> np.ndarray | dict[str, np.ndarray]:
        if self._painter is None:
            return self.state_observation()
        state = np.array([np.clip(self._state[2], -np.pi, np.pi), SPEED], np.float32)
        image = self._painter.paint(self._state, self._obstacle, OBSTACLE_RADIUS, CAR_RADIUS)
        if self.person != "none":  # the demonstrator's hand holds the car (kinesthetic teaching)
            image = person_view(image, *self._painter.pixel(*self._state[:2]), self.person)
        self._last_obs = {STATE: state, IMAGE: image}
        return dict(self._last_obs)

    def _info(self, success: bool, collision: bool, off_road: bool) -> dict[str, Any]:
        return {
            "is_success": success,
            "collision": collision,
            "off_road": off_road,
            "passed_side": self._passed_side,
            "perturbation": self._perturbation,
        }

    # Exposed for experts, gates and plots (never part of the observation contract).
    @property
    def obstacle(self) -> np.ndarray:
        return self._obstacle.copy()

    @property
    def trail(self) -> np.ndarray:
        return np.array(self._trail)


class ForkDiscreteEnv(ForkEnv):
    """Fork with steering in ``n_bins`` evenly spaced values from -1 to 1 (``Discrete(n_bins)``)."""

    def __init__(self, render_mode: str | None = None, perturb: float = 0.0, max_steps: int = MAX_STEPS, n_bins: int = 5,
                 gust: float = 0.0, obs: str = "state", image_size: int = IMAGE_SIZE, person: str = "none") -> None:
        super().__init__(render_mode=render_mode, perturb=perturb, max_steps=max_steps, gust=gust, obs=obs,
                         image_size=image_size, person=person)
        if n_bins < 2:
            raise ValueError(f"n_bins must be >= 2, got {n_bins}")
        self.bins = np.linspace(-1.0, 1.0, n_bins)
        self.action_space = spaces.Discrete(n_bins)

    def _steering(self, action: Any) -> float:
        a = int(np.asarray(action).reshape(-1)[0])
        if not 0 <= a < len(self.bins):
            raise ValueError(f"action {a} outside Discrete({len(self.bins)})")
        return float(self.bins[a])

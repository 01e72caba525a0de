"""``metaworld/<task>``: every Meta-World v3 task, seeded per episode, with its scripted expert.

Built with ``gym.make('Meta-World/MT1', env_name=task, seed=0)``. Out of the box that env ignores
``reset(seed=...)`` (``SawyerXYZEnv.reset`` drops the seed) and picks one of 50 goals fixed at
construction with an RNG that carries over from episode to episode, so the same seed does not give the
same episode. This adapter makes seeding reproducible: ``reset(seed=s)`` reseeds the env's RNG and lets
the task draw a fresh object/goal placement from it (Meta-World's own ``seeded_rand_vec`` mode, with the
task's rejection sampling intact). Every seed is its own placement, so demos (seeds 0..N-1) and
evaluation (seeds 1000..) never share a goal.

Observation (float32, 39): hand xyz, gripper opening, object poses, the previous frame's copy, goal xyz.
Action (4): hand delta xyz and gripper effort in [-1, 1]. ``info["is_success"]`` is Meta-World's
``info["success"]`` reached at any step of the episode; the episode ends on success unless
``end_on_success=False``; the step limit is 500 (Meta-World's ``max_path_length``).

``obs="relative"`` appends nine dimensions to that observation (48 in all): goal - hand, object - hand
and goal - object. They are computed from the 39 above, so they add no information, only a shape that
makes a goal-to-action map easy to learn from few goals. The expert reads the first 39 either way.
``obs="pixels"`` (``ilkit.envs.spaces``) gives a dict instead: ``state`` (float32, 4) = hand xyz and gripper
opening (the robot's proprioception), ``image`` (``image_size`` square, default 84, uint8) = the env's
``camera`` (``corner2``: the whole table and the arm) rendered after every reset and step, turned upright as
``render()`` turns it. Those images are drawn without shadows, reflections or multisampling
(``PixelCamera``): in software EGL they cost ~17 ms instead of ~240 ms (shadows are most of it), the picture
otherwise the same. Objects and goal come from the image only; the expert reads the full (39,) state from its
env (``state_observation()``, ``ilkit.envs.experts.expert_state``). ``render()`` is unchanged (``size``).
``RELATIVE_POLICY_DIMS`` are the dimensions a policy reads to see only the offsets, the gripper opening
and the object's orientation (``ilkit train --obs-dims 3,7:11,39:48``): no absolute position, so what it
learns at 10 goals carries to the next. Every scripted expert of the default tasks acts on offsets
only (object - hand, goal - hand), so nothing it needs is hidden.

``reach-v3``'s expert (``ReachExpert``) is also a supervisor: its ``risk`` predicate, for HG-DAgger's auto
gate, fires when the hand has stopped, or moves away from the goal, before the fingertips are there.
Reach measures success at the fingertips' centre, 4.5 cm below the hand the observation reports, and the
scripted expert steers the hand onto the goal; so the fingertips end 4.5 cm from it, inside the 5 cm
radius by 5 mm. A learner whose hand stops 1-3 cm short of the goal therefore fails, while its actions
stay within a few hundredths of the expert's (too close for an action-deviation gate to tell from
noise). It also costs an action (``ReachExpert.action_cost``, for ``--gate-deviation regret``): the
hand's distance to the goal after the move.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.envs.adapter import Adapter
from ilkit.envs.experts import expert_state, flat_state
from ilkit.envs.optional import require
from ilkit.envs.registry import EnvSpec
from ilkit.envs.spaces import IMAGE, STATE, check_last_obs, pixel_space
from ilkit.errors import IlkitError

MAX_STEPS = 500
CAMERA = "corner2"
RENDER_SIZE = 160  # MuJoCo renders in software here (~0.25 s a frame at this size): keep frames small
IMAGE_SIZE = 84  # obs="pixels" images: as cheap as 64 (~17 ms in software EGL) and the goal marker stays visible
OBS_MODES = ("full", "relative", "pixels")
BASE_DIM = 39
HAND, OBJECT, GOAL = slice(0, 3), slice(4, 7), slice(36, 39)
RELATIVE_POLICY_DIMS = (3, 7, 8, 9, 10, *range(BASE_DIM, BASE_DIM + 9))
PREV_HAND = slice(18, 21)
TCP_OFFSET = np.array([0.0, 0.0, -0.045])
"""The fingertips' centre (where reach's success is judged) relative to the observed hand."""
REACH_RADIUS = 0.05
"""Meta-World reach-v3's success radius around the goal."""
STALL_SPEED = 5e-4
"""Hand travel per step (m) under which ``ReachExpert.risk`` calls the hand stopped: below the expert's own slowest
steps (its first, from rest, and its last before success), so the predicate stays quiet on the expert's episodes
(``tests/envs/test_metaworld.py`` checks it)."""
ACTION_SCALE = 0.01
"""Meta-World's mocap travel (m) per unit of a position action (``SawyerXYZEnv.action_scale``)."""


def relative_features(obs: np.ndarray) -> np.ndarray:
    """goal - hand, object - hand, goal - object (each xyz) of Meta-World observations ``(..., 39)``."""
    hand, obj, goal = obs[..., HAND], obs[..., OBJECT], obs[..., GOAL]
    return np.concatenate([goal - hand, obj - hand, goal - obj], axis=-1)


def _import_metaworld(env: str) -> Any:
    # MuJoCo picks its GL backend at import; without a display only EGL works (software llvmpipe is fine).
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "egl"
    return require("metaworld", "metaworld", env)


def tasks(env: str = "metaworld/<task>") -> list[str]:
    """All Meta-World v3 task names (``push-v3``, ...); ``env`` names the requester in a missing-package error."""
    mw = _import_metaworld(env)
    return sorted(mw.env_dict.ALL_V3_ENVIRONMENTS)


def _find_wrapper(env: gym.Env, name: str) -> gym.Env:
    while not type(env).__name__ == name:
        if not hasattr(env, "env"):
            raise IlkitError(f"Meta-World env has no {name} wrapper (metaworld version changed?)")
        env = env.env
    return env


class MetaWorldEnv(Adapter):
    """One Meta-World task with reproducible per-seed placements and ``info['is_success']``."""

    gym_id = "ilkit/MetaWorld-v0"

    def __init__(self, task: str, render_mode: str | None = None, end_on_success: bool = True,
                 max_steps: int = MAX_STEPS, camera: str = CAMERA, size: int = RENDER_SIZE, obs: str = "full",
                 image_size: int = IMAGE_SIZE) -> None:
        _import_metaworld(f"metaworld/{task}")
        if not 1 <= max_steps <= MAX_STEPS:
            raise IlkitError(f"metaworld/{task}: max_steps must be in [1, {MAX_STEPS}] (Meta-World's limit), got {max_steps}")
        if obs not in OBS_MODES:
            raise IlkitError(f"metaworld/{task}: obs must be one of {', '.join(OBS_MODES)}, got {obs!r}")
        if obs == "pixels" and not 16 <= image_size <= 480:
            raise IlkitError(f"metaworld/{task}: image_size must be in [16, 480] pixels, got {image_size}")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # num_goals=1: MT1 pre-draws 50 goals by resetting the env 50 times (seconds); we draw our own per seed.
            env = gym.make("Meta-World/MT1", env_name=task, seed=0, num_goals=1, render_mode=render_mode, camera_name=camera,
                           width=size, height=size, terminate_on_success=bool(end_on_success),
                           max_episode_steps=int(max_steps), disable_env_checker=True)
        super().__init__(env, task=task, render_mode=render_mode, end_on_success=end_on_success, max_steps=max_steps,
                         camera=camera, size=size, obs=obs, image_size=image_size)
        self.task = task
        self.end_on_success = bool(end_on_success)
        self.relative = obs == "relative"
        self.pixels = obs == "pixels"
        base = env.unwrapped
        selector = _find_wrapper(env, "RandomTaskSelectWrapper")
        selector.toggle_sample_tasks_on_reset(False)
        base.set_task(selector.tasks[0])  # fully observable (goal in the observation), task data set
        base._freeze_rand_vec = False  # draw a placement at every reset ...
        base.seeded_rand_vec = True  # ... from the env's own seeded RNG (not the global numpy one)
        space = base.sawyer_observation_space
        low, high = space.low.astype(np.float32), space.high.astype(np.float32)
        if self.relative:  # a - b lies in [low_a - high_b, high_a - low_b]
            pairs = [(low[a] - high[b], high[a] - low[b]) for a, b in ((GOAL, HAND), (OBJECT, HAND), (GOAL, OBJECT))]
            low = np.concatenate([low, *[lo for lo, _ in pairs]])
            high = np.concatenate([high, *[hi for _, hi in pairs]])
        self.state_space = gym.spaces.Box(low, high, dtype=np.float32)
        """The space of ``state_observation()`` (the observation with ``obs="full"``; ``"relative"``: that one)."""
        self.observation_space: gym.Space = self.state_space
        self._camera: PixelCamera | None = None
        if self.pixels:
            self._camera = PixelCamera(base, camera, int(image_size))
            proprio = gym.spaces.Box(low[:4], high[:4], dtype=np.float32)
            self.observation_space = pixel_space(proprio, image_size, image_size)
        self._last_full: np.ndarray | None = None
        self._last_obs: dict[str, np.ndarray] | None = None
        self.action_space = base.action_space
        self.metadata = {**base.metadata, "render_fps": int(round(1.0 / base.dt))}
        self._succeeded = False

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict]:
        if seed is not None:
            self.env.unwrapped.seed(int(seed))  # reseeds the placement RNG and the spaces
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obs, info = self.env.reset()
        self._succeeded = False
        info = dict(info)
        info["is_success"] = False
        return self._observe(obs), info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(np.asarray(action, dtype=np.float32))
        self._succeeded = self._succeeded or bool(info.get("success", 0.0))
        info = dict(info)
        info["is_success"] = self._succeeded
        return self._observe(obs), float(reward), bool(terminated), bool(truncated), info

    def _observe(self, obs: np.ndarray) -> Any:
        obs = np.asarray(obs, dtype=np.float32)
        self._last_full = obs
        if self.relative:
            return np.concatenate([obs, relative_features(obs)])
        if self._camera is None:
            return obs
        self._last_obs = {STATE: obs[:4].copy(), IMAGE: self._camera.render()}
        return dict(self._last_obs)

    def state_observation(self, seen: Any = None) -> np.ndarray:
        """The observation ``obs="full"`` gives now (39,), whatever ``obs`` is: what the scripted expert reads.
        ``seen``: the pixel observation the caller acts on; an IlkitError if it is not this env's last one (the
        caller holds another env's observation)."""
        if self._camera is not None:
            check_last_obs(self._last_obs, seen, f"metaworld/{self.task}")
        last = self._last_full
        if last is None:
            raise IlkitError(f"metaworld/{self.task}: no observation yet: reset the env first")
        return last.copy()

    def render(self) -> np.ndarray | None:
        viewer = getattr(self.env.unwrapped.mujoco_renderer, "viewer", None)
        if self._camera is not None and viewer is not None:
            viewer.make_context_current()  # PixelCamera's context was current; Gymnasium's viewer assumes its own is
        frame = self.env.render()
        # corner2 is mounted upside down: its frames come out turned by 180 degrees (rows and columns).
        return None if frame is None else np.ascontiguousarray(np.asarray(frame)[::-1, ::-1])

    def frame_renderer(self) -> "SnapshotRenderer":
        """A renderer of this env's frames from state snapshots, for a thread other than the one stepping it."""
        return SnapshotRenderer(self)

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()  # its GL context; a later observation would open a new one
        super().close()


class PixelCamera:
    """Renders one fixed camera of a Meta-World env at ``size`` x ``size`` for pixel observations: upright (as
    ``MetaWorldEnv.render`` turns frames), without shadows, reflections or multisampling (the cost of
    software rendering), in a GL context of its own, made current at every frame."""

    def __init__(self, base: Any, camera: str, size: int) -> None:
        import mujoco

        self.model, self.data = base.model, base.data
        self.camera = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera < 0:
            raise IlkitError(f"Meta-World has no camera {camera!r}: use one of "
                             f"{', '.join(self.model.camera(i).name for i in range(self.model.ncam))}")
        self.size = int(size)
        self._renderer: Any = None

    def render(self) -> np.ndarray:
        """The camera's picture of the simulation now: a fresh (size, size, 3) uint8 array."""
        import mujoco

        if self._renderer is None:  # made on first use, so envs that never render open no GL context
            quality = self.model.vis.quality
            samples, quality.offsamples = quality.offsamples, 0  # read once, when the context is made
            try:
                self._renderer = mujoco.Renderer(self.model, self.size, self.size)
            finally:
                quality.offsamples = samples
            for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
                self._renderer.scene.flags[flag] = False
        self._renderer.update_scene(self.data, camera=self.camera)
        return np.ascontiguousarray(self._renderer.render()[::-1, ::-1])

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class SnapshotRenderer:
    """Renders ``MetaWorldEnv`` frames (the same camera, size and orientation as ``render()``) from a copy of the
    simulation state, so that a background thread can draw while the env keeps stepping.

    ``snapshot()`` copies the state (call it in the thread that steps the env); ``render(snapshot)`` draws it
    as an (H, W, 3) uint8 frame (call it from one other thread only: its GL context lives there). MuJoCo
    releases the GIL while it renders, so control steps go on meanwhile."""

    def __init__(self, env: MetaWorldEnv) -> None:
        base = env.unwrapped
        renderer = base.mujoco_renderer
        self.model, self.data = base.model, base.data
        self.camera, self.height, self.width = int(renderer.camera_id), int(renderer.height), int(renderer.width)
        self._renderer: Any = None

    def snapshot(self) -> Any:
        import copy

        return copy.copy(self.data)  # MjData's copy is a full copy of the state and its derived quantities

    def render(self, snapshot: Any) -> np.ndarray:
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self.height, self.width)
        self._renderer.update_scene(snapshot, camera=self.camera)
        return np.ascontiguousarray(self._renderer.render()[::-1, ::-1])


class MetaWorldExpert:
    """The task's scripted policy from ``metaworld.policies``, its actions clipped to the action space.

    It acts from the state observation (Meta-World's policies parse positions out of its first 39
    dimensions); the env is read once for its task name and action bounds, and, with ``obs="pixels"``, for
    the state observation at every step (``ilkit.envs.experts.expert_state``).
    """

    kind = "scripted"
    interface = "scripted"
    task: str | None = None
    """The one task a subclass supervises (None: any task)."""

    def __init__(self, env: gym.Env) -> None:
        task = env.get_wrapper_attr("task")
        if self.task is not None and task != self.task:
            raise IlkitError(f"{type(self).__name__} supervises metaworld/{self.task}, not metaworld/{task}")
        policies = require("metaworld.policies", "metaworld", f"metaworld/{task}")
        if task not in policies.ENV_POLICY_MAP:
            raise IlkitError(f"metaworld/{task} has no scripted policy in metaworld.policies")
        self.env = env
        self.name = f"metaworld-{task}-scripted"
        self.policy = policies.ENV_POLICY_MAP[task]()
        self.low, self.high = env.action_space.low, env.action_space.high

    def reset(self, *, seed: int | None = None) -> None:
        pass  # the scripted policies are deterministic and stateless

    def act(self, obs: Any) -> np.ndarray:
        """The action at ``obs`` (a state observation, or a pixel one of the env this expert is bound to)."""
        state = np.asarray(expert_state(self.env, obs), dtype=np.float64)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "Constant(s) may be too high": clipping is what we do next
            action = self.policy.get_action(state[:BASE_DIM])
        return np.clip(action, self.low, self.high).astype(np.float32)


class ReachExpert(MetaWorldExpert):
    """reach-v3's scripted expert, which is also its supervisor: ``risk`` (the auto gate takes over) and
    ``action_cost`` (``--gate-deviation regret``), both of the observation alone (see the module docstring)."""

    task = "reach-v3"

    @staticmethod
    def risk(obs: Any) -> bool:
        """True when the hand stopped (or moves away from the goal) short of success.

        Reads hand, previous hand and goal from the first 39 dimensions. The first frame after a reset (hand
        equal to its previous copy) is not a stop; neither is a hand whose fingertips are within the radius.
        """
        o = flat_state(obs, "ReachExpert.risk")
        hand, prev, goal = o[HAND], o[PREV_HAND], o[GOAL]
        if np.array_equal(hand, prev) or np.linalg.norm(hand + TCP_OFFSET - goal) <= REACH_RADIUS:
            return False
        v = hand - prev
        return bool(np.linalg.norm(v) < STALL_SPEED or float(v @ (goal - hand)) < 0.0)

    @staticmethod
    def action_cost(obs: Any, action: Any) -> float:
        """The one-step cost of ``action`` at ``obs``: the hand's distance to the goal after the commanded move,
        in full steps (``ACTION_SCALE``), the move clipped to the action space as the env does.

        The scripted expert steers the hand straight at the goal, so the gap between two actions' costs is the
        progress one gives up against the other (``--gate-deviation regret``): a learner's proposal that is off
        by 0.2 sideways while the hand is 10 cm away gives up about 0.002 of a step, one that turns back gives
        up to 2. It is at most the actions' distance (triangle inequality), so at equal ``tau`` the regret gate
        takes over on a subset of the action gate's steps.
        """
        o = flat_state(obs, "ReachExpert.action_cost")
        move = np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[:3], -1.0, 1.0) * ACTION_SCALE
        return float(np.linalg.norm(o[HAND] + move - o[GOAL]) / ACTION_SCALE)


EXPERTS: dict[str, type[MetaWorldExpert]] = {"reach-v3": ReachExpert}
"""Tasks whose expert is more than the scripted policy (a supervisor too); every other task gets ``MetaWorldExpert``."""


def _make(task: str):
    return lambda render_mode=None, **kw: MetaWorldEnv(task, render_mode=render_mode, **kw)


def spec_for(task: str) -> EnvSpec:
    """The EnvSpec of ``metaworld/<task>``; unknown tasks are a one-line error listing some that exist."""
    names = tasks(f"metaworld/{task}")
    if task not in names:
        near = [n for n in names if task.split("-")[0] in n][:6] or names[:6]
        raise IlkitError(f"unknown Meta-World task {task!r}: use one of {', '.join(near)}, ... ({len(names)} tasks)")
    return EnvSpec(f"metaworld/{task}", _make(task), EXPERTS.get(task, MetaWorldExpert))

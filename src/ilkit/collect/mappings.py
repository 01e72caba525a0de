"""Per env, how a person's device command becomes that env's action, in each recording mode.

Modes (``MODES``):

- ``teleop``: remote control. Keyboard and gamepad move the agent (fork steers, pusht and Meta-World
  move the agent's target or the hand, LunarLander fires engines); the mouse pointer is the target.
- ``kinesthetic``: the person grabs the agent itself with the mouse (left button near it) and drags it;
  the recorded action is the env action that reproduces the dragged motion. The person's hand and arm
  are drawn into the frames while dragging (``hand_pixel``).
- ``puppet``: leader-follower. The device moves a leader, a kinematic ghost of the agent with no contact
  dynamics; the follower (the env's agent) tracks it with its own controller, and its tracking commands
  are the recorded actions.

A mapping keeps per-episode state (the grab, the leader) and is reset with each episode. A new env
needs only a mapping class here, registered in ``MAPPINGS``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.collect.devices import Command, Device, GamepadDevice, KeyboardDevice, MouseDevice
from ilkit.envs.render import draw_person_hand
from ilkit.errors import IlkitError

MODES = ("teleop", "kinesthetic", "puppet")
GRAB_RADIUS_PX = 24.0
"""How near the agent (frame pixels) a press must land to grab it."""
LEADER_COLOUR = np.array([255, 255, 255], np.float64)


class EnvMapping:
    """Base class: the modes and devices an env supports, the per-episode state, the overlays.

    Subclasses define ``teleop``, ``drag`` and ``follow`` (world-coordinate logic) and ``agent_world``."""

    env_name = "env"
    modes: tuple[str, ...] = MODES
    refusals: dict[str, str] = {}
    """Mode or device -> why this env refuses it (one line)."""
    keyboard: dict[str, str] = {}
    """Key-table label -> keyboard control (``ilkit.collect.devices.KEYBOARD_AXES``)."""
    grip = False
    gain = 1.0
    """Default keyboard and gamepad gain."""
    point_horizon = 1
    """Steps ahead of the agent a pointer aims to command the motion it shows (``expert_target``)."""
    drag_horizon = 1
    """The same for a hand dragging the agent (kinesthetic)."""
    lead_horizon = 1
    """Steps ahead of the agent a puppet's leader sits to make the follower move as shown."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self.space = env.action_space
        self._geometry: Any = None
        self.reset(None)

    # ---- setup ----
    def check(self, mode: str, device: str) -> None:
        """One-line errors for a mode or device this env does not support."""
        if mode not in MODES:
            raise IlkitError(f"--mode {mode!r}: use one of {', '.join(MODES)}")
        for what in (mode, device):
            if what in self.refusals:
                raise IlkitError(f"{self.env_name}: {self.refusals[what]}")
        if mode not in self.modes:
            raise IlkitError(f"{self.env_name}: --mode {mode} does not fit this env (use {', '.join(self.modes)})")
        if mode in ("kinesthetic",) and device != "mouse":
            raise IlkitError(f"--mode kinesthetic drags the agent with the mouse: use --device mouse, not {device}")

    def device(self, name: str, *, engage_key: str | None = None) -> Device:
        """The device ``name`` set up for this env (its controls, its gain)."""
        if name == "keyboard":
            dev = KeyboardDevice(tuple(self.keyboard.values()), grip=self.grip, gain=self.gain, engage_key=engage_key)
            labels = {axis: label for label, axis in self.keyboard.items()}
            dev.controls = {labels.get(k, k): v for k, v in dev.controls.items()}
            return dev
        if name == "mouse":
            dev = MouseDevice()
            dev.controls = {"target": "pointer", "grab": "button1"}
            if self.grip:
                dev.controls.update({"height": "wheel", "grip": "button3"})
            return dev
        if name == "gamepad":
            return GamepadDevice(gain=self.gain)
        raise IlkitError(f"--device {name!r}: use keyboard, mouse or gamepad")

    @property
    def geometry(self) -> Any:
        if self._geometry is None:
            from ilkit.envs.geometry import frame_geometry

            self._geometry = frame_geometry(self.env)
        return self._geometry

    def reset(self, obs: np.ndarray | None) -> None:
        """Forgets the grab and puts the leader on the agent (``obs``: the episode's first observation)."""
        self.grabbing = False
        self.grab_pixel: tuple[float, float] | None = None
        self.leader = None if obs is None else self.agent_world(obs).astype(np.float64)
        self.filtered: np.ndarray | None = None

    # ---- one step ----
    def act(self, mode: str, cmd: Command, obs: np.ndarray) -> np.ndarray:
        """The (Da,) action (as datasets store it) for ``cmd`` at ``obs`` in ``mode``."""
        if mode == "teleop":
            a = self.teleop(cmd, obs)
        elif mode == "kinesthetic":
            self._update_grab(cmd, obs)
            a = self.drag(self.pointer_world(cmd, obs), obs) if self.grabbing else self.idle(obs)
        else:
            if self.leader is None:
                self.leader = self.agent_world(obs).astype(np.float64)
            self.leader = self.move_leader(cmd, obs, self.leader)
            a = self.follow(self.leader, obs)
        return self._to_space(a)

    def started(self, mode: str, cmd: Command, obs: np.ndarray) -> bool:
        """Whether the person has begun (the reset phase ends): any motion, the agent grabbed, or the pointer on it."""
        if mode == "kinesthetic":
            return cmd.engaged and cmd.pointer is not None and self._near_agent(cmd.pointer, obs)
        if cmd.pointer is not None:
            return cmd.engaged or self._near_agent(cmd.pointer, obs)
        return cmd.active

    def _update_grab(self, cmd: Command, obs: np.ndarray) -> None:
        if not cmd.engaged:
            self.grabbing, self.grab_pixel = False, None
        elif not self.grabbing and cmd.pointer is not None and self._near_agent(cmd.pointer, obs):
            self.grabbing = True
        if self.grabbing and cmd.pointer is not None:
            self.grab_pixel = cmd.pointer

    def _near_agent(self, pointer: tuple[float, float], obs: np.ndarray) -> bool:
        px = self.geometry.to_pixel(self.agent_world(obs))
        return bool(np.hypot(px[0] - pointer[0], px[1] - pointer[1]) <= GRAB_RADIUS_PX)

    def pointer_world(self, cmd: Command, obs: np.ndarray) -> np.ndarray:
        """The world point under the pointer (the agent's own position when the pointer is outside the frame)."""
        if cmd.pointer is None:
            return self.agent_world(obs)
        return np.asarray(self.geometry.to_world(np.asarray(cmd.pointer, np.float64)), np.float64)

    def _to_space(self, a: Any) -> np.ndarray:
        if isinstance(self.space, gym.spaces.Discrete):
            return np.array([int(a)], np.int64)
        a = np.asarray(a, np.float64).reshape(self.space.shape)
        return np.clip(a, self.space.low, self.space.high).astype(np.float32).reshape(-1)

    # ---- drawing (display and, while dragging, recorded frames) ----
    def hand_pixel(self, mode: str) -> tuple[float, float] | None:
        """Where the person's hand is in the frame (kinesthetic, while dragging), else None."""
        return self.grab_pixel if mode == "kinesthetic" and self.grabbing else None

    def camera_frame(self, frame: np.ndarray, mode: str) -> np.ndarray:
        """The frame a camera would record: with the person's hand and arm in view while they drag."""
        hand = self.hand_pixel(mode)
        return frame if hand is None else draw_person_hand(frame, *hand)

    def display_frame(self, frame: np.ndarray, mode: str) -> np.ndarray:
        """The frame shown to the person: the camera's, plus the puppet's leader as a translucent ghost."""
        frame = self.camera_frame(frame, mode)
        if mode != "puppet" or self.leader is None:
            return frame
        u, v = self.geometry.to_pixel(self.leader)
        out = frame.astype(np.float64)
        h, w, _ = out.shape
        rr, cc = np.ogrid[:h, :w]
        disc = (rr - v) ** 2 + (cc - u) ** 2 <= (0.03 * max(h, w) + 3) ** 2
        out[disc] = 0.5 * out[disc] + 0.5 * LEADER_COLOUR
        return out.astype(np.uint8)

    # ---- per env ----
    def agent_world(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def teleop(self, cmd: Command, obs: np.ndarray) -> Any:
        raise NotImplementedError

    def idle(self, obs: np.ndarray) -> Any:
        raise NotImplementedError

    def drag(self, target: np.ndarray, obs: np.ndarray) -> Any:
        raise NotImplementedError

    def move_leader(self, cmd: Command, obs: np.ndarray, leader: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def follow(self, leader: np.ndarray, obs: np.ndarray) -> Any:
        raise NotImplementedError

    def expert_target(self, obs: np.ndarray, action: np.ndarray, horizon: int) -> np.ndarray:
        """Where the agent will be ``horizon`` steps on if it keeps executing ``action`` (world), for
        synthetic operators that point, drag or lead along an expert's path."""
        raise IlkitError(f"{self.env_name}: no pointer model of an expert's action (a synthetic mouse, kinesthetic or puppet operator)")

    def move_for(self, action: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """The (3,) ``Command.move`` (at gain 1) whose teleop action is ``action``: a keyboard or gamepad
        operator's intent (the inverse of ``teleop`` for motion commands)."""
        raise IlkitError(f"{self.env_name}: no keyboard model of an expert's action (a synthetic keyboard or gamepad operator)")

    def grip_for(self, action: np.ndarray) -> float | None:
        """The gripper state (-1 open, +1 closed) ``action`` asks for, None where the env has no gripper."""
        return None


class ForkMapping(EnvMapping):
    """Fork: the car drives forward by itself; a person decides its steering.

    Keyboard/gamepad: steering = the left-right command. Mouse: the pointer's x is a lateral target the
    car steers toward. Kinesthetic: the dragged car's lateral motion, turned into the steering that
    reproduces it. Puppet: the leader is a ghost car moved sideways; the follower steers onto its line."""

    env_name = "fork"
    keyboard = {"steer_left": "left", "steer_right": "right"}
    gain = 0.6
    point_horizon = 8  # LOOKAHEAD / (SPEED * DT)
    lead_horizon = 8
    LOOKAHEAD = 0.8  # world units ahead the mouse's lateral target (and the leader) is aimed at
    POINT_GAIN = 0.5  # fraction of the heading error the mouse's steering closes per step
    FOLLOW_GAIN = 0.35  # the same for the puppet's follower: slower, it lags its leader
    LEADER_SPEED = 0.15  # world units per step at full command

    def __init__(self, env: gym.Env) -> None:
        from ilkit.envs import fork

        self.speed, self.dt, self.max_turn = fork.SPEED, fork.DT, fork.MAX_TURN
        super().__init__(env)

    def agent_world(self, obs: np.ndarray) -> np.ndarray:
        return np.array([obs[0], obs[1]], np.float64)

    def _steer_to_heading(self, heading: float, obs: np.ndarray, gain: float = 1.0) -> float:
        """The steering that closes ``gain`` of the heading error in one step (clipped to [-1, 1])."""
        return float(np.clip(gain * (heading - float(obs[2])) / (self.max_turn * self.dt), -1, 1))

    def _steer_toward_x(self, x: float, obs: np.ndarray, lookahead: float) -> float:
        return self._steer_to_heading(float(np.arctan2(x - float(obs[0]), lookahead)), obs, self.POINT_GAIN)

    def teleop(self, cmd: Command, obs: np.ndarray) -> Any:
        if cmd.pointer is not None:
            return self._discrete(self._steer_toward_x(self.pointer_world(cmd, obs)[0], obs, self.LOOKAHEAD))
        return self._discrete(float(cmd.move[0]))

    def idle(self, obs: np.ndarray) -> Any:
        return self._discrete(0.0)

    def drag(self, target: np.ndarray, obs: np.ndarray) -> Any:
        step = self.speed * self.dt
        dx = float(np.clip(target[0] - obs[0], -0.95 * step, 0.95 * step))
        return self._discrete(self._steer_to_heading(float(np.arcsin(dx / step)), obs))

    def move_leader(self, cmd: Command, obs: np.ndarray, leader: np.ndarray) -> np.ndarray:
        if cmd.pointer is not None:
            x = self.pointer_world(cmd, obs)[0] if cmd.engaged else leader[0]
        else:
            x = leader[0] + self.LEADER_SPEED * float(cmd.move[0])
        return np.array([x, float(obs[1]) + self.LOOKAHEAD], np.float64)

    def follow(self, leader: np.ndarray, obs: np.ndarray) -> Any:
        heading = float(np.arctan2(leader[0] - obs[0], self.LOOKAHEAD))
        return self._discrete(self._steer_to_heading(heading, obs, self.FOLLOW_GAIN))

    def expert_target(self, obs: np.ndarray, action: np.ndarray, horizon: int) -> np.ndarray:
        """The car's position after ``horizon`` steps at the action's steering (an arc)."""
        steer = float(self._continuous(action))
        th = float(obs[2]) + steer * self.max_turn * self.dt * np.arange(1, horizon + 1)
        step = self.speed * self.dt
        return np.array([obs[0] + step * np.sin(th).sum(), obs[1] + step * np.cos(th).sum()], np.float64)

    def move_for(self, action: np.ndarray, obs: np.ndarray) -> np.ndarray:
        return np.array([self._continuous(action), 0.0, 0.0])

    def _discrete(self, steer: float) -> Any:
        if isinstance(self.space, gym.spaces.Discrete):
            bins = np.asarray(self.env.unwrapped.bins)
            return int(np.argmin(np.abs(bins - steer)))
        return np.array([steer])

    def _continuous(self, action: np.ndarray) -> float:
        if isinstance(self.space, gym.spaces.Discrete):
            return float(np.asarray(self.env.unwrapped.bins)[int(np.asarray(action).reshape(-1)[0])])
        return float(np.asarray(action).reshape(-1)[0])


class PushTMapping(EnvMapping):
    """PushT: the action is the agent's target on the 512 x 512 table (a PD controller drives it there).

    Mouse: the pointer is the target (diffusion_policy's collector). Keyboard/gamepad: the target is a
    step from the agent in the pressed direction. Kinesthetic: the grabbed agent's target is the
    pointer. Puppet: the leader is a ghost agent; the follower's target chases it through a first-order lag."""

    env_name = "pusht"
    keyboard = {"left": "left", "right": "right", "up": "forward", "down": "back"}
    gain = 1.0
    STEP_PX = 12.0  # frame pixels per step at full command (keyboard, gamepad)
    FOLLOW_ALPHA = 0.5

    def agent_world(self, obs: np.ndarray) -> np.ndarray:
        return np.array([obs[0], obs[1]], np.float64)

    def _step_from(self, point: np.ndarray, move: np.ndarray) -> np.ndarray:
        u, v = self.geometry.to_pixel(point)
        return np.asarray(self.geometry.to_world(np.array([u + self.STEP_PX * move[0], v - self.STEP_PX * move[1]])), np.float64)

    def teleop(self, cmd: Command, obs: np.ndarray) -> Any:
        if cmd.pointer is not None:
            return self.pointer_world(cmd, obs)
        return self._step_from(self.agent_world(obs), cmd.move)

    def idle(self, obs: np.ndarray) -> Any:
        return self.agent_world(obs)

    def drag(self, target: np.ndarray, obs: np.ndarray) -> Any:
        return target

    def move_leader(self, cmd: Command, obs: np.ndarray, leader: np.ndarray) -> np.ndarray:
        if cmd.pointer is not None:
            return self.pointer_world(cmd, obs) if cmd.engaged else leader
        return self._step_from(leader, cmd.move)

    def follow(self, leader: np.ndarray, obs: np.ndarray) -> Any:
        prev = self.agent_world(obs) if self.filtered is None else self.filtered
        self.filtered = prev + self.FOLLOW_ALPHA * (leader - prev)
        return self.filtered

    def expert_target(self, obs: np.ndarray, action: np.ndarray, horizon: int) -> np.ndarray:
        return np.asarray(action, np.float64).reshape(-1)[:2]


class MetaWorldMapping(EnvMapping):
    """Meta-World: the action is the hand's motion (1 cm a step at 1) and the gripper effort.

    Keyboard/gamepad move the hand along the camera's right and up-the-screen directions on the table's
    plane, and in height (w/s, right stick); ``g`` (pad A, right mouse button) toggles the gripper.
    Mouse and kinesthetic: the hand goes to the point under the pointer on the horizontal plane through
    it (wheel: height). Puppet: the leader is a ghost hand; the follower moves a fraction of the way to it
    each step."""

    env_name = "metaworld"
    keyboard = {"left": "left", "right": "right", "away": "forward", "toward": "back", "raise": "raise", "lower": "lower"}
    grip = True
    gain = 1.0
    ACTION_SCALE = 0.01
    WHEEL_M = 0.01  # height per wheel click
    FOLLOW_GAIN = 0.5
    POINT_STEPS = 10  # the hand closes 1/POINT_STEPS of its distance to the pointer per step (mouse)
    DRAG_STEPS = 3  # the same for a dragged hand (kinesthetic): it stays near the grab
    lead_horizon = 2  # 1 / FOLLOW_GAIN
    point_horizon = POINT_STEPS
    drag_horizon = DRAG_STEPS

    def reset(self, obs: np.ndarray | None) -> None:
        super().reset(obs)
        self.plane_z: float | None = None
        self.grip_effort = -1.0

    def agent_world(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs[0:3], np.float64)

    def _screen_axes(self, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unit world directions (on the horizontal plane through ``at``) of screen-right and screen-up."""
        u, v = self.geometry.to_pixel(at)
        right = np.asarray(self.geometry.to_world(np.array([u + 10.0, v]), z=float(at[2])), np.float64) - at
        up = np.asarray(self.geometry.to_world(np.array([u, v - 10.0]), z=float(at[2])), np.float64) - at
        return right / max(np.linalg.norm(right), 1e-9), up / max(np.linalg.norm(up), 1e-9)

    def _delta(self, move: np.ndarray, at: np.ndarray) -> np.ndarray:
        right, up = self._screen_axes(at)
        return move[0] * right + move[1] * up + np.array([0.0, 0.0, move[2]])

    def pointer_world(self, cmd: Command, obs: np.ndarray) -> np.ndarray:
        hand = self.agent_world(obs)
        if self.plane_z is None:
            self.plane_z = float(hand[2])
        self.plane_z += self.WHEEL_M * float(cmd.wheel)
        if cmd.pointer is None:
            return hand
        return np.asarray(self.geometry.to_world(np.asarray(cmd.pointer, np.float64), z=self.plane_z), np.float64)

    def _with_grip(self, xyz: np.ndarray, cmd_grip: float | None = None) -> np.ndarray:
        if cmd_grip is not None:
            self.grip_effort = cmd_grip
        return np.concatenate([np.clip(xyz, -1, 1), [self.grip_effort]])

    def teleop(self, cmd: Command, obs: np.ndarray) -> Any:
        if cmd.pointer is not None:
            target = self.pointer_world(cmd, obs) if cmd.engaged else self.agent_world(obs)
            return self._with_grip((target - self.agent_world(obs)) / (self.ACTION_SCALE * self.POINT_STEPS), cmd.grip)
        return self._with_grip(self._delta(cmd.move, self.agent_world(obs)), cmd.grip)

    def idle(self, obs: np.ndarray) -> Any:
        return self._with_grip(np.zeros(3))

    def act(self, mode: str, cmd: Command, obs: np.ndarray) -> np.ndarray:
        if mode != "teleop":
            self.grip_effort = cmd.grip
        return super().act(mode, cmd, obs)

    def drag(self, target: np.ndarray, obs: np.ndarray) -> Any:
        return self._with_grip((target - self.agent_world(obs)) / (self.ACTION_SCALE * self.DRAG_STEPS))

    def move_leader(self, cmd: Command, obs: np.ndarray, leader: np.ndarray) -> np.ndarray:
        if cmd.pointer is not None:
            return self.pointer_world(cmd, obs) if cmd.engaged else leader
        return leader + self.ACTION_SCALE * self._delta(cmd.move, leader)

    def follow(self, leader: np.ndarray, obs: np.ndarray) -> Any:
        return self._with_grip(self.FOLLOW_GAIN * (leader - self.agent_world(obs)) / self.ACTION_SCALE)

    def expert_target(self, obs: np.ndarray, action: np.ndarray, horizon: int) -> np.ndarray:
        a = np.clip(np.asarray(action, np.float64).reshape(-1), -1, 1)
        return self.agent_world(obs) + self.ACTION_SCALE * horizon * a[:3]

    def move_for(self, action: np.ndarray, obs: np.ndarray) -> np.ndarray:
        a = np.asarray(action, np.float64).reshape(-1)
        right, up = self._screen_axes(self.agent_world(obs))
        m01 = np.linalg.lstsq(np.stack([right[:2], up[:2]], axis=1), a[:2], rcond=None)[0]
        return np.array([m01[0], m01[1], a[2]])

    def grip_for(self, action: np.ndarray) -> float | None:
        return 1.0 if float(np.asarray(action).reshape(-1)[3]) > 0 else -1.0


class LunarLanderMapping(EnvMapping):
    """LunarLander: keys fire engines (discrete: one engine a step, main first; continuous: main throttle
    full on Up, side throttle from left/right). No body a person could hold or lead: teleop only."""

    env_name = "lunarlander"
    modes = ("teleop",)
    refusals = {"kinesthetic": "--mode kinesthetic needs an agent a person can grab, and a lander in flight has none; use --mode teleop",
                "puppet": "--mode puppet needs a leader the lander could track kinematically, and thrust-only flight has none; use --mode teleop",
                "mouse": "--device mouse points at a target, and the lander has no target to point at; use --device keyboard or gamepad"}
    keyboard = {"main_engine": "forward", "fire_left": "left", "fire_right": "right"}

    def agent_world(self, obs: np.ndarray) -> np.ndarray:
        return np.asarray(obs[0:2], np.float64)

    def teleop(self, cmd: Command, obs: np.ndarray) -> Any:
        main, side = float(cmd.move[1]), float(cmd.move[0])
        if isinstance(self.space, gym.spaces.Discrete):
            return 2 if main > 0.5 else 1 if side < -0.5 else 3 if side > 0.5 else 0
        return np.array([1.0 if main > 0.5 else -1.0, side])

    def idle(self, obs: np.ndarray) -> Any:
        return self.teleop(Command(), obs)

    def move_for(self, action: np.ndarray, obs: np.ndarray) -> np.ndarray:
        a = np.asarray(action, np.float64).reshape(-1)
        if isinstance(self.space, gym.spaces.Discrete):
            return {0: np.zeros(3), 1: np.array([-1.0, 0, 0]), 2: np.array([0, 1.0, 0]), 3: np.array([1.0, 0, 0])}[int(a[0])]
        return np.array([a[1] if abs(a[1]) > 0.5 else 0.0, 1.0 if a[0] > 0 else 0.0, 0.0])


MAPPINGS: dict[str, type[EnvMapping]] = {
    "fork": ForkMapping,
    "fork-discrete": ForkMapping,
    "pusht": PushTMapping,
    "lunarlander": LunarLanderMapping,
    "lunarlander-continuous": LunarLanderMapping,
}


def mapping_for(env_name: str, env: gym.Env) -> EnvMapping:
    """The mapping of env ``env_name`` bound to ``env``; a one-line error for an env with none."""
    cls = MetaWorldMapping if env_name.startswith("metaworld/") else MAPPINGS.get(env_name)
    if cls is None:
        known = ", ".join([*MAPPINGS, "metaworld/<task>"])
        raise IlkitError(f"env {env_name!r} has no teleop mapping yet (one of {known}); a new env needs one in ilkit.collect.mappings")
    return cls(env)

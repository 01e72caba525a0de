"""The base of every env's teleop mapping (``ilkit.collect.mappings`` has one per env): how a person's
device command becomes the env's action, in each recording mode.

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
needs only a subclass in ``ilkit.collect.mappings``, registered in its ``MAPPINGS``.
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

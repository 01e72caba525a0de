"""Per env, how a person's device command becomes that env's action (the base class and the modes are in
``ilkit.collect.mapping``): fork, pusht, Meta-World, LunarLander. A new env needs only a subclass here,
registered in ``MAPPINGS``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from ilkit.collect.devices import Command
from ilkit.collect.mapping import EnvMapping
from ilkit.errors import IlkitError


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

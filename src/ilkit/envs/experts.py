"""Experts: one interface whether the expert is a script or a person at a teleop device.

An expert is asked for an action at the state in front of it. Collection records its actions, DAgger
asks it to relabel the learner's states, and a gate decides when it takes over. The interface is the
same in all three, so a human device can stand wherever a script does.

What a simulated supervisor knows about its task lives on its expert too, as optional methods that
HG-DAgger's auto gate looks up (``getattr(expert, "risk", None)``); an expert without them is still an
expert, and the gate says in one line which one a setting needs:

- ``risk(obs) -> bool``: the state is risky, the supervisor takes over (fork, Meta-World reach).
- ``action_cost(obs, action) -> float``: a continuous expert's one-step cost of executing ``action``
  (Meta-World reach), for ``--gate-deviation regret``.
- ``action_scores(obs) -> (n,)``: a discrete expert's preference per choice, its action the argmax
  (LunarLander), for ``--gate-deviation regret``.

Each depends on the observation alone (one expert answers for every rollout env's gate), so a script
defines them as static methods: ``ExpertClass.risk`` is then the same function the registry reports.
They read state observations; given a pixel observation (a dict) they raise a one-line error.

Pixel observations (``obs="pixels"``, ``ilkit.envs.spaces``) hold only the agent's proprioception and an
image, not what a script needs (the obstacle, the goal). A scripted expert therefore acts on the state of
the env it is bound to (``make_expert(name, env)``): ``expert_state(env, obs)`` is ``obs`` itself for a
state observation, and ``env.state_observation(obs)`` for a pixel one, the observation ``obs="state"``
would have given at that step. That call checks ``obs`` against the env's last observation, so an expert
bound to another env (such as the probe env the parallel runner binds experts to, which never steps) is a
one-line error, not a wrong action.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from ilkit.envs.fork import CAR_RADIUS, OBSTACLE_RADIUS, ROAD_HALF_WIDTH
from ilkit.errors import IlkitError


@runtime_checkable
class Expert(Protocol):
    """``act(obs) -> action`` for one observation, plus metadata recorded in the dataset."""

    name: str
    kind: str  # "scripted" | "human"
    interface: str  # dataset interface vocabulary: "scripted", "keyboard", "mouse", ...

    def reset(self, *, seed: int | None = None) -> None: ...

    def act(self, obs: np.ndarray) -> Any: ...


def expert_state(env: gym.Env, obs: Any) -> np.ndarray:
    """The state observation a scripted expert acts on: ``obs`` itself, or for a pixel observation (a dict) the
    state observation of ``env`` (the env the expert is bound to, which produced ``obs``); see above."""
    if not isinstance(obs, Mapping):
        return np.asarray(obs)
    if env is None:
        raise IlkitError("a scripted expert given a pixel observation needs its env: make_expert(name, env)")
    return np.asarray(env.get_wrapper_attr("state_observation")(obs))


def flat_state(obs: Any, who: str) -> np.ndarray:
    """``obs`` as a flat float64 array; a pixel observation (a dict) is a one-line error naming ``who``."""
    if isinstance(obs, Mapping):
        raise IlkitError(f"{who} reads a state observation, got a pixel observation (keys {', '.join(obs)}): "
                         "pass it env.state_observation() of the env that produced it")
    return np.asarray(obs, dtype=np.float64).reshape(-1)


class ForkExpert:
    """Picks left or right at random per episode (about 50/50) and steers around the obstacle.

    It decides late: it drives straight at the obstacle until ``DECIDE`` units before it, then swerves
    at full steering. States before that point are the same for both sides, and the time left leaves
    no room for a policy that hesitates (averages the two sides) for more than a step or two.
    If the car is already committed to the other side (a learner's state, as DAgger visits), the
    expert follows that side instead of crossing the obstacle's path. Committed means clearly beside
    the obstacle on that side (more than ``BESIDE`` from its line), or, within the swing and before the
    obstacle, nearer its line and heading that way by more than ``LEAN_HEADING`` (leaning), on either
    half of the road. A car that starts to swerve up to ``EARLY`` before the decision point (heading
    either way by more than ``COMMIT_HEADING``) is let through to that side, instead of being steered
    back to the centre line until the decision point.
    Its labels then stay consistent with one mode, as its own demos are: on a learner's states the label
    is a function of the state wherever the car leans, and the episode's side decides only at states
    that do not lean (a deterministic learner can fit that; random sides there average out). Its own
    rollouts reach the swing heading straight, so the heading rules do not change its demos.
    """

    name = "fork-scripted"
    kind = "scripted"
    interface = "scripted"
    DECIDE = 1.45
    MAX_HEADING = 1.2
    COMMIT_HEADING = 0.1
    LEAN_HEADING = 0.03
    BESIDE = 0.3
    EARLY = 0.6

    def __init__(self, env: Any, noise: float = 0.05, clearance: float = 1.0) -> None:
        self.env = env
        base = env.unwrapped
        self.bins: np.ndarray | None = getattr(base, "bins", None)
        self.noise = noise
        self.clearance = clearance
        self.side = 1.0
        self._rng = np.random.default_rng()

    def reset(self, *, seed: int | None = None) -> None:
        self._rng = np.random.default_rng(seed)
        self.side = float(self._rng.choice([-1.0, 1.0]))

    def steering(self, obs: np.ndarray) -> float:
        """The noiseless continuous steering command for one state observation (6,)."""
        x, y, heading, _, dx, dy = (float(v) for v in flat_state(obs, "ForkExpert.steering")[:6])
        ox, oy = x + dx, y + dy
        in_swing = y >= oy - self.DECIDE
        if not in_swing and y >= oy - self.DECIDE - self.EARLY and abs(heading) > self.COMMIT_HEADING:
            in_swing, self.side = True, float(np.sign(heading))  # an early swerve: let it commit to that side
        beside_other = (x - ox) * self.side < -self.BESIDE
        leaning_other = in_swing and dy > 0 and abs(x - ox) < self.BESIDE and heading * self.side < -self.LEAN_HEADING
        if dy > -0.5 and (beside_other or leaning_other):
            self.side = -self.side  # already committed to the other side: follow it
        swing = float(in_swing) * np.clip((oy + 1.5 - y) / 1.0, 0.0, 1.0)
        target = (ox + self.side * self.clearance) * swing
        heading_wanted = np.clip(3.0 * (target - x), -self.MAX_HEADING, self.MAX_HEADING)
        return float(np.clip(4.0 * (heading_wanted - heading), -1.0, 1.0))

    @staticmethod
    def risk(obs: Any, obstacle_margin: float = 0.2, edge_margin: float = 0.3) -> bool:
        """True when the car is within ``obstacle_margin`` of touching the obstacle or ``edge_margin`` of the road edge."""
        x, _, _, _, dx, dy = (float(v) for v in flat_state(obs, "ForkExpert.risk")[:6])
        near_obstacle = np.hypot(dx, dy) < OBSTACLE_RADIUS + CAR_RADIUS + obstacle_margin
        near_edge = abs(x) > ROAD_HALF_WIDTH - CAR_RADIUS - edge_margin
        return bool(near_obstacle or near_edge)

    def act(self, obs: Any) -> Any:
        """The action at ``obs`` (a state or pixel observation of the env this expert is bound to)."""
        noise = self.noise * self._rng.standard_normal()
        steer = float(np.clip(self.steering(expert_state(self.env, obs)) + noise, -1.0, 1.0))
        if self.bins is not None:
            return int(np.argmin(np.abs(self.bins - steer)))
        return np.array([steer], np.float32)

"""Synthetic operators: a scripted expert passed through a person's interface, recorded by the recorder.

An operator model plays a person at a device. Each control step it sees the state from ``latency``
ago (a person's reaction time), asks the expert what to do there, and turns the answer into device
input: keys held (a key is on or off: the command is quantized), a gamepad's stick (with its dead zone),
a pointer aimed at where the expert is heading (with pointing noise), a hand dragging the agent
(smooth motion: a first-order low-pass, and the person in the camera's view), or a leader the follower
tracks (the follower's controller adds its own lag). That input goes to the real device and mapping
and through ``RecordSession``, the code path a person's recording takes, so the data differ only by
what the interface does to them.

Defaults (``OPERATORS``). Reaction time: about 0.2 s to a visual cue (simple visual reaction times are
near 0.2-0.25 s; Welford, "Reaction Times", 1980), less (0.1 s) where the person feels the robot
through their own hand (kinesthetic) or a leader arm (puppet). Pointing noise: 2 window pixels (std)
for the mouse, 1 for a hand or leader, in a window that shows the frame twice its size.
Keyboard intent noise: std 0.1 of a full command before a key is pressed or released; gamepad stick
noise std 0.05. These are documented modelling choices, not measurements of people.
"""

from __future__ import annotations

from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ilkit.collect.devices import GAIN_RANGE, KEYBOARD_AXES, PAD_AXES, PAD_BUTTONS, GRIP_KEY, InputState
from ilkit.collect.session import RecordSession
from ilkit.errors import IlkitError

INTERFACES = ("keyboard", "gamepad", "mouse", "kinesthetic", "puppet")
MODE_OF = {"keyboard": ("teleop", "keyboard"), "gamepad": ("teleop", "gamepad"), "mouse": ("teleop", "mouse"),
           "kinesthetic": ("kinesthetic", "mouse"), "puppet": ("puppet", "mouse")}
"""Interface -> (recording mode, device)."""


@dataclass(frozen=True)
class OperatorModel:
    """How a synthetic person uses one interface."""

    interface: str
    latency_s: float
    """Reaction time: the operator acts on the state this long ago."""
    noise: float
    """Keyboard and gamepad: std of the intended command; pointers: std of the aim in window pixels."""
    smoothing: float = 1.0
    """Fraction of the way a dragged hand moves to its aim each step (1: none; kinesthetic motion is smooth)."""

    def latency_steps(self, fps: float) -> int:
        """The reaction time in control steps at ``fps``."""
        return int(round(self.latency_s * fps))


OPERATORS: dict[str, OperatorModel] = {
    "keyboard": OperatorModel("keyboard", latency_s=0.2, noise=0.1),
    "gamepad": OperatorModel("gamepad", latency_s=0.2, noise=0.05),
    "mouse": OperatorModel("mouse", latency_s=0.2, noise=2.0),
    "kinesthetic": OperatorModel("kinesthetic", latency_s=0.1, noise=1.0, smoothing=0.5),
    "puppet": OperatorModel("puppet", latency_s=0.1, noise=1.0),
}


class SyntheticOperator:
    """Produces the ``InputState`` a person modelled by ``model`` would give ``session``'s device, from
    ``expert``'s actions at delayed states. ``seed`` seeds its noise; ``scale`` is the window's pixels per
    frame pixel (pointing noise is in window pixels, where the person's hand moves the pointer)."""

    def __init__(self, session: RecordSession, expert: Any, model: OperatorModel, *, fps: float, seed: int = 0,
                 scale: float = 2.0) -> None:
        if model.interface not in INTERFACES:
            raise IlkitError(f"operator interface {model.interface!r}: use one of {', '.join(INTERFACES)}")
        self.session, self.expert, self.model = session, expert, model
        self.latency = model.latency_steps(fps)
        self.scale = float(scale)
        self.rng = np.random.default_rng(seed)
        self.mapping, self.device = session.mapping, session.device
        self.keys = session.keys
        self._ep: Any = None
        self._seen: deque[np.ndarray] = deque(maxlen=self.latency + 1)
        self._aim: np.ndarray | None = None

    def input(self) -> InputState:
        """The operator's input for the session's current step."""
        s = self.session
        if s.ep is not self._ep:  # a new episode: forget the old one, turn the gain up, start
            self._ep = s.ep
            self.expert.reset(seed=s.ep.seed)
            self._seen.clear()
            self._aim = None
        self._seen.append(np.asarray(s.obs))
        if s.phase == "review":  # the expert failed here: a person would not keep it
            return InputState(pressed=(self.keys.episode["discard"][0],))
        pressed: list[str] = []
        if s.phase == "reset":
            pressed.append(self.keys.episode["save"][0])  # starts recording at once
            if hasattr(self.device, "gain") and self.model.interface == "keyboard":
                pressed += ["plus"] * int(np.ceil(np.log(GAIN_RANGE[1] / self.device.gain) / np.log(1.25) + 1e-9))
        seen = self._seen[0]  # the state ``latency`` steps ago (the first state early on)
        action = np.asarray(self.expert.act(seen), np.float64).reshape(-1)
        kind = self.model.interface
        if kind == "keyboard":
            return self._keyboard(action, seen, pressed)
        if kind == "gamepad":
            return self._gamepad(action, seen, pressed)
        return self._pointer(action, seen, pressed)

    def _grip_toggle(self, action: np.ndarray) -> bool:
        want = self.mapping.grip_for(action)
        return want is not None and np.sign(want) != np.sign(getattr(self.device, "_grip", -1.0))

    def _keyboard(self, action: np.ndarray, seen: np.ndarray, pressed: list[str]) -> InputState:
        intent = self.mapping.move_for(action, seen) + self.rng.normal(0.0, self.model.noise, 3)
        held = set()
        for name in self.device.axes:
            key, axis, sign = KEYBOARD_AXES[name]
            if intent[axis] * sign > 0.5:  # a key is on or off: press it once the intent passes half a full command
                held.add(key)
        if self._grip_toggle(action):
            pressed.append(GRIP_KEY)
        return InputState(held=frozenset(held), pressed=tuple(pressed))

    def _gamepad(self, action: np.ndarray, seen: np.ndarray, pressed: list[str]) -> InputState:
        intent = np.clip(self.mapping.move_for(action, seen) + self.rng.normal(0.0, self.model.noise, 3), -1, 1)
        dz = self.device.dead_zone
        axes = [0.0] * 5
        for index, (axis, sign) in PAD_AXES.items():
            m = intent[axis]
            axes[index] = 0.0 if m == 0 else float(sign * np.sign(m) * (dz + abs(m) * (1 - dz)))
        buttons = {PAD_BUTTONS["grip"]} if self._grip_toggle(action) else set()
        return InputState(pressed=tuple(pressed), axes=tuple(axes), pad_buttons=frozenset(buttons))

    def _pointer(self, action: np.ndarray, seen: np.ndarray, pressed: list[str]) -> InputState:
        m, obs = self.mapping, np.asarray(self.session.obs)
        kind = self.model.interface
        horizon = {"puppet": m.lead_horizon, "mouse": m.point_horizon}.get(kind, m.drag_horizon)
        here = m.agent_world(obs)
        aim = m.expert_target(seen, action, horizon)
        if kind != "mouse":  # a hand or leader moves relative to where the agent is now
            aim = here + (aim - m.agent_world(seen))
        wheel = 0.0
        if len(aim) == 3:  # a height: the wheel moves the pointer's plane there, a click at a time
            plane = getattr(m, "plane_z", None)
            plane = float(here[2]) if plane is None else plane
            wheel = float(np.clip(np.round((aim[2] - plane) / m.WHEEL_M), -3, 3))
        base = m.geometry.to_pixel(here)
        offset = m.geometry.to_pixel(aim) + self.rng.normal(0.0, self.model.noise / self.scale, 2) - base
        if kind == "kinesthetic":  # the hand's motion is smooth: a low-pass on where it pulls, relative to the agent
            prev = np.zeros(2) if self._aim is None else self._aim
            offset = prev + self.model.smoothing * (offset - prev)
            if not m.grabbing:
                offset = np.zeros(2)  # the hand closes on the agent first
        self._aim = offset
        px = base + offset
        buttons = {1}
        if self._grip_toggle(action):
            buttons.add(3)
        return InputState(pressed=tuple(pressed), pointer=(float(px[0]), float(px[1])), buttons=frozenset(buttons), wheel=wheel)


def operate(session: RecordSession, operator: SyntheticOperator, *, max_steps: int = 1_000_000) -> int:
    """Runs ``session`` with ``operator`` until it is done; returns the control steps taken. A session
    that does not finish within ``max_steps`` is an error (an expert that fails through this interface)."""
    for step in range(max_steps):
        if session.done:
            return step
        session.step(operator.input())
    raise IlkitError(f"synthetic {operator.model.interface} operator: {session.saved} of {session.episodes} episodes after {max_steps} steps "
                     f"({session.discarded} failed and were discarded)")


def record_with_operator(env_name: str, out: str | Path, interface: str, episodes: int, *, seed: int = 0,
                         fps: float | None = None, env_kwargs: dict[str, Any] | None = None, model: OperatorModel | None = None,
                         max_steps: int | None = None) -> RecordSession:
    """Records ``episodes`` successful episodes of ``env_name``'s scripted expert through ``interface``
    (``OPERATORS[interface]`` unless ``model``) into dataset ``out`` (created, or appended to), through the
    recorder's own session. ``fps`` is the control rate the person records at (latency in steps follows
    from it; default the recorder's). Failed episodes are discarded and the next seed is tried.
    Returns the finished session (saved and discarded counts)."""
    from ilkit.collect.human import default_fps
    from ilkit.collect.record import RecordConfig, interface_of, open_dataset, setup
    from ilkit.envs.registry import make_expert

    if interface not in MODE_OF:
        raise IlkitError(f"interface {interface!r}: use one of {', '.join(MODE_OF)}")
    mode, device_name = MODE_OF[interface]
    cfg = RecordConfig(env=env_name, mode=mode, device=device_name, episodes=episodes, seed=seed,
                       env_kwargs=dict(env_kwargs or {}), resume=(Path(out) / "meta" / "info.json").is_file())
    env, mapping, device, keys = setup(cfg, connected=False)
    model = model or OPERATORS[interface]
    rate = fps if fps is not None else default_fps(env)
    ds = open_dataset(cfg, out, env)
    session = RecordSession(env, mapping, device, ds, keys, mode=mode, episodes=episodes, seed=seed, operator=f"model:{interface}",
                            interface=interface_of(mode, device_name), source="expert", redo_discarded=False,
                            extra_tags={"operator_model": asdict(model), "latency_steps": model.latency_steps(rate), "control_fps": rate})
    operator = SyntheticOperator(session, make_expert(env_name, env), model, fps=rate, seed=seed)
    operate(session, operator, max_steps=max_steps or 2000 * episodes + 20_000)
    env.close()
    return session

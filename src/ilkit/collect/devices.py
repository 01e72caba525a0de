"""Teleop devices behind one interface: ``poll(InputState) -> Command``.

A window (``ilkit.collect.window``), a test script or a synthetic operator (``ilkit.collect.operators``)
fills an ``InputState`` once per control step: the keys held, the pointer, the mouse buttons and wheel,
the gamepad's axes and buttons. A device turns it into a ``Command`` in device terms (a motion in
[-1, 1]^3, a gripper, a pointer, whether the take-over or grab control is held); an env's mapping
(``ilkit.collect.mappings``) turns the command into that env's action. A new device needs only ``poll``.

Axes of ``Command.move``: 0 right (+) / left (-), 1 forward or up the screen (+), 2 height (+ up).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ilkit.errors import IlkitError

DEVICES = ("keyboard", "mouse", "gamepad")

KEYBOARD_AXES: dict[str, tuple[str, int, float]] = {
    "left": ("Left", 0, -1.0),
    "right": ("Right", 0, 1.0),
    "forward": ("Up", 1, 1.0),
    "back": ("Down", 1, -1.0),
    "raise": ("w", 2, 1.0),
    "lower": ("s", 2, -1.0),
}
"""Keyboard control name -> (keysym, axis of ``Command.move``, sign)."""
GRIP_KEY = "g"
GAIN_KEYS = {"gain_up": "plus", "gain_down": "minus"}
GAIN_STEP, GAIN_RANGE = 1.25, (0.05, 1.0)

PAD_DEAD_ZONE = 0.15
PAD_AXES = {0: (0, 1.0), 1: (1, -1.0), 4: (2, -1.0)}
"""Gamepad axis index -> (axis of ``Command.move``, sign): left stick x/y, right stick y (SDL's Xbox layout)."""
PAD_BUTTONS = {"grip": 0, "engage": 5}
"""Gamepad button indices (SDL's Xbox layout): A toggles the gripper, RB is the take-over / grab button."""


@dataclass(frozen=True)
class InputState:
    """What the person's devices say at one control step (a window samples it; a script may build it)."""

    held: frozenset[str] = frozenset()
    """Keysyms held now."""
    pressed: tuple[str, ...] = ()
    """Keysyms pressed since the previous step, in order."""
    pointer: tuple[float, float] | None = None
    """Pointer position in frame pixels (u right, v down), None when outside the frame."""
    buttons: frozenset[int] = frozenset()
    """Mouse buttons held: 1 left, 2 middle, 3 right."""
    wheel: float = 0.0
    """Wheel clicks since the previous step (+ away from the person)."""
    axes: tuple[float, ...] = ()
    """Gamepad axes in [-1, 1]."""
    pad_buttons: frozenset[int] = frozenset()
    """Gamepad buttons held."""
    time: float = 0.0
    """When the state was sampled (``time.perf_counter`` seconds): the start of input-to-action latency."""
    closed: bool = False
    """The window was closed."""


@dataclass
class Command:
    """A device's reading in device terms."""

    move: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """(3,) motion in [-1, 1] per axis, already scaled by ``gain``."""
    grip: float = -1.0
    """Gripper: -1 open, +1 closed."""
    pointer: tuple[float, float] | None = None
    """Frame pixels of the pointer (mouse only)."""
    engaged: bool = False
    """The take-over (HG-DAgger) or grab (kinesthetic, puppet) control is held."""
    wheel: float = 0.0
    gain: float = 1.0

    @property
    def active(self) -> bool:
        """Whether the person is doing anything (a motion, or the engage control)."""
        return bool(np.any(self.move != 0) or self.engaged)


class Device(Protocol):
    """Turns one ``InputState`` into a ``Command``; ``controls`` are the keys it steers with (for key tables)."""

    name: str
    controls: dict[str, str]

    def poll(self, state: InputState) -> Command: ...


class KeyboardDevice:
    """Arrows (and w/s for height) move; ``g`` toggles the gripper; ``+``/``-`` scale the motion (gain).

    ``axes`` picks the controls an env uses (names of ``KEYBOARD_AXES``); ``grip`` adds the gripper key."""

    name = "keyboard"

    def __init__(self, axes: tuple[str, ...], *, grip: bool = False, gain: float = 1.0, engage_key: str | None = None) -> None:
        unknown = [a for a in axes if a not in KEYBOARD_AXES]
        if unknown:
            raise IlkitError(f"keyboard: unknown control {unknown[0]!r} (use {', '.join(KEYBOARD_AXES)})")
        self.axes, self.gain, self.engage_key = tuple(axes), float(gain), engage_key
        self.controls = {a: KEYBOARD_AXES[a][0] for a in axes}
        if grip:
            self.controls["grip"] = GRIP_KEY
        self.controls.update(GAIN_KEYS)
        self._grip = -1.0

    def poll(self, state: InputState) -> Command:
        for key in state.pressed:
            if key in ("plus", "equal", "KP_Add"):
                self.gain = min(GAIN_RANGE[1], self.gain * GAIN_STEP)
            elif key in ("minus", "KP_Subtract"):
                self.gain = max(GAIN_RANGE[0], self.gain / GAIN_STEP)
            elif key == GRIP_KEY and "grip" in self.controls:
                self._grip = -self._grip
        move = np.zeros(3)
        for a in self.axes:
            key, axis, sign = KEYBOARD_AXES[a]
            if key in state.held:
                move[axis] += sign
        engaged = self.engage_key is not None and self.engage_key in state.held
        return Command(move=np.clip(move, -1, 1) * self.gain, grip=self._grip, engaged=engaged, gain=self.gain)


class MouseDevice:
    """The pointer is the target; the left button grabs (kinesthetic, puppet) or takes over (HG-DAgger);
    the wheel moves the height; the right button toggles the gripper."""

    name = "mouse"
    controls: dict[str, str] = {}

    def __init__(self, gain: float = 1.0) -> None:
        self.gain = float(gain)
        self._grip = -1.0
        self._right_was = False

    def poll(self, state: InputState) -> Command:
        right = 3 in state.buttons
        if right and not self._right_was:
            self._grip = -self._grip
        self._right_was = right
        move = np.array([0.0, 0.0, float(np.clip(state.wheel, -1, 1))]) * self.gain
        return Command(move=move, grip=self._grip, pointer=state.pointer, engaged=1 in state.buttons, wheel=state.wheel, gain=self.gain)


class GamepadDevice:
    """Left stick moves in the plane, right stick y the height (dead zone ``PAD_DEAD_ZONE``, rescaled so
    motion starts from 0 at its edge); RB takes over or grabs; A toggles the gripper."""

    name = "gamepad"
    controls: dict[str, str] = {}

    def __init__(self, gain: float = 1.0, dead_zone: float = PAD_DEAD_ZONE) -> None:
        if not 0 <= dead_zone < 1:
            raise IlkitError(f"gamepad dead zone must be in [0, 1), got {dead_zone}")
        self.gain, self.dead_zone = float(gain), float(dead_zone)
        self._grip = -1.0
        self._a_was = False

    def poll(self, state: InputState) -> Command:
        move = np.zeros(3)
        for index, (axis, sign) in PAD_AXES.items():
            if index < len(state.axes):
                v = float(np.clip(state.axes[index], -1, 1))
                mag = max(0.0, (abs(v) - self.dead_zone) / (1 - self.dead_zone))
                move[axis] = sign * np.sign(v) * mag
        a = PAD_BUTTONS["grip"] in state.pad_buttons
        if a and not self._a_was:
            self._grip = -self._grip
        self._a_was = a
        return Command(move=move * self.gain, grip=self._grip, engaged=PAD_BUTTONS["engage"] in state.pad_buttons, gain=self.gain)


def list_gamepads() -> list[str]:
    """Names of the gamepads pygame sees now (initialises pygame's joystick module)."""
    import pygame

    pygame.joystick.init()
    return [pygame.joystick.Joystick(i).get_name() for i in range(pygame.joystick.get_count())]


def require_gamepad() -> str:
    """The first gamepad's name; a one-line error when none is connected."""
    pads = list_gamepads()
    if not pads:
        raise IlkitError("--device gamepad: no gamepad connected (pygame sees none); plug one in or use --device keyboard or mouse")
    return pads[0]

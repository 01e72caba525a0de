"""The teleop window (pygame): shows the env with an overlay and samples the person's input every step.

``Window.poll()`` turns pygame's events into an ``InputState`` (keys as X keysym names, the pointer in
frame pixels, mouse buttons and wheel, gamepad axes and buttons); ``Window.show(frame, lines)`` draws a
frame, scaled, with a side panel of text. ``drive`` runs a session (anything with ``step(InputState)``,
``display_frame()``, ``decorate(frame)`` and ``done``) at a fixed control rate: input is sampled and the
env stepped every control step; frames are drawn in a background thread where the env can render from a
state snapshot (MuJoCo), else only when the time since the last one is at least twice what a frame
costs, so a slow renderer drops frames instead of slowing control. Headless it runs under
``SDL_VIDEODRIVER=dummy`` (tests post events to pygame's queue); under Xvfb it is a real X window.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np

from ilkit.collect.devices import InputState
from ilkit.envs.optional import require
from ilkit.errors import IlkitError

PANEL_WIDTH = 270
SDL_TO_KEYSYM = {"right": "Right", "left": "Left", "up": "Up", "down": "Down", "escape": "Escape", "space": "space",
                 "return": "Return", "backspace": "BackSpace", "=": "equal", "+": "plus", "-": "minus", "keypad +": "KP_Add",
                 "keypad -": "KP_Subtract", "tab": "Tab", "left shift": "Shift_L", "right shift": "Shift_R"}
"""pygame's key names -> X keysym names (single letters and digits are the same in both)."""


def keysym(pygame_key: int) -> str:
    """The X keysym name of a pygame key code (``pygame.K_RIGHT`` -> ``Right``)."""
    import pygame

    name = pygame.key.name(pygame_key)
    return SDL_TO_KEYSYM.get(name, name)


class Session(Protocol):
    done: bool

    def step(self, inp: InputState) -> Any: ...

    def display_frame(self) -> np.ndarray: ...

    def decorate(self, frame: np.ndarray) -> np.ndarray: ...


class Window:
    """A pygame window of one frame size (``frame_shape`` (H, W)) shown ``scale`` times larger, plus a text panel."""

    def __init__(self, title: str, frame_shape: tuple[int, int], scale: float = 2.0) -> None:
        # A software window surface: SDL's accelerated one takes a GL context that MuJoCo's EGL renderer then cannot.
        os.environ.setdefault("SDL_FRAMEBUFFER_ACCELERATION", "0")
        pygame = require("pygame", "teleop", "ilkit record")
        self.pg = pygame
        pygame.display.init()
        pygame.font.init()
        pygame.joystick.init()
        self.scale = float(scale)
        self.frame_h, self.frame_w = int(frame_shape[0]), int(frame_shape[1])
        self.view_w, self.view_h = int(round(self.frame_w * self.scale)), int(round(self.frame_h * self.scale))
        try:
            self.screen = pygame.display.set_mode((self.view_w + PANEL_WIDTH, max(self.view_h, 360)))
        except pygame.error as e:
            raise IlkitError(f"cannot open a window ({e}); set DISPLAY, or run under xvfb-run") from None
        pygame.display.set_caption(title)
        self.font = pygame.font.Font(None, 22)
        self.held: set[str] = set()
        self.buttons: set[int] = set()
        self.pointer: tuple[float, float] | None = None
        self.pads = [pygame.joystick.Joystick(i) for i in range(pygame.joystick.get_count())]

    def poll(self) -> InputState:
        """Everything that happened since the last poll, as one ``InputState``."""
        pg = self.pg
        pressed: list[str] = []
        wheel, closed = 0.0, False
        for e in pg.event.get():
            if e.type == pg.QUIT:
                closed = True
            elif e.type == pg.KEYDOWN:
                k = keysym(e.key)
                self.held.add(k)
                pressed.append(k)
            elif e.type == pg.KEYUP:
                self.held.discard(keysym(e.key))
            elif e.type == pg.MOUSEMOTION:
                self.pointer = self._to_frame(e.pos)
            elif e.type == pg.MOUSEBUTTONDOWN and e.button in (1, 2, 3):
                self.buttons.add(e.button)
                self.pointer = self._to_frame(e.pos)
            elif e.type == pg.MOUSEBUTTONUP and e.button in (1, 2, 3):
                self.buttons.discard(e.button)
            elif e.type == pg.MOUSEWHEEL:
                wheel += float(e.y)
            elif e.type == pg.JOYDEVICEADDED:
                self.pads = [pg.joystick.Joystick(i) for i in range(pg.joystick.get_count())]
        axes: tuple[float, ...] = ()
        pad_buttons: frozenset[int] = frozenset()
        if self.pads:
            pad = self.pads[0]
            axes = tuple(pad.get_axis(i) for i in range(pad.get_numaxes()))
            pad_buttons = frozenset(i for i in range(pad.get_numbuttons()) if pad.get_button(i))
        return InputState(held=frozenset(self.held), pressed=tuple(pressed), pointer=self.pointer, buttons=frozenset(self.buttons),
                          wheel=wheel, axes=axes, pad_buttons=pad_buttons, time=time.perf_counter(), closed=closed)

    def _to_frame(self, pos: tuple[int, int]) -> tuple[float, float] | None:
        u, v = (pos[0] + 0.5) / self.scale - 0.5, (pos[1] + 0.5) / self.scale - 0.5  # pixel centres (ilkit.envs.geometry)
        return (u, v) if -0.5 <= u < self.frame_w - 0.5 and -0.5 <= v < self.frame_h - 0.5 else None

    def show(self, frame: np.ndarray, lines: list[str]) -> None:
        """Draws ``frame`` (H, W, 3) uint8 scaled, and ``lines`` of text in the side panel (a line starting
        with ``!`` is highlighted; a tab splits a line into two columns)."""
        pg = self.pg
        surf = pg.surfarray.make_surface(np.ascontiguousarray(np.asarray(frame, np.uint8).transpose(1, 0, 2)))
        if surf.get_size() != (self.view_w, self.view_h):
            surf = pg.transform.scale(surf, (self.view_w, self.view_h))
        self.screen.fill((24, 24, 28))
        self.screen.blit(surf, (0, 0))
        y = 10
        for line in lines:
            colour = (250, 200, 90) if line.startswith("!") else (230, 230, 230)
            for k, part in enumerate(line.lstrip("!").split("\t")[:2]):
                self.screen.blit(self.font.render(part, True, colour), (self.view_w + 12 + 110 * k, y))
            y += 20
        pg.display.flip()

    def save(self, path: str | Path) -> Path:
        """Saves what the window shows now as an image (PNG by suffix)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.pg.image.save(self.screen, str(path))
        return path

    def close(self) -> None:
        self.pg.display.quit()


@dataclass
class DriveStats:
    control_steps: int
    frames_shown: int
    seconds: float
    frame_seconds: float = 0.0
    """Time spent rendering and drawing the frames shown."""

    @property
    def frame_ms(self) -> float:
        return 1000.0 * self.frame_seconds / max(self.frames_shown, 1)

    @property
    def control_fps(self) -> float:
        return self.control_steps / max(self.seconds, 1e-9)

    @property
    def display_fps(self) -> float:
        return self.frames_shown / max(self.seconds, 1e-9)


class FrameWorker:
    """Renders frames in a background thread from state snapshots (``renderer.snapshot()`` in the control
    thread, ``renderer.render(snapshot)`` in the worker), so a slow renderer never holds up control."""

    def __init__(self, renderer: Any) -> None:
        self.renderer = renderer
        self._cv = threading.Condition()
        self._job: Any = None
        self._frame: np.ndarray | None = None
        self._busy, self._stop = False, False
        self.seconds = 0.0
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._loop, name="ilkit-frames", daemon=True)
        self._thread.start()

    @property
    def busy(self) -> bool:
        return self._busy

    def submit(self) -> None:
        """Starts rendering the env's state now (no-op while a frame is in flight)."""
        if self._busy:
            return
        job = self.renderer.snapshot()
        with self._cv:
            self._job, self._busy = job, True
            self._cv.notify()

    def take(self) -> np.ndarray | None:
        """The newest finished frame, once (None: none since the last take)."""
        if self.error is not None:
            raise IlkitError(f"background rendering failed: {type(self.error).__name__}: {self.error}")
        with self._cv:
            frame, self._frame = self._frame, None
        return frame

    def _loop(self) -> None:
        while True:
            with self._cv:
                while self._job is None and not self._stop:
                    self._cv.wait()
                if self._stop:
                    return
                job, self._job = self._job, None
            t0 = time.perf_counter()
            try:
                frame = self.renderer.render(job)
            except BaseException as e:  # noqa: BLE001 - reported by take() in the control thread
                self.error = e
                frame = None
            with self._cv:
                self.seconds += time.perf_counter() - t0
                self._frame, self._busy = frame, False

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=5)


def drive(session: Session, window: Window, fps: float, overlay: Callable[[Any, float], list[str]],
          *, max_steps: int | None = None, on_frame: Callable[[Window, int], None] | None = None,
          background: Any = None) -> DriveStats:
    """Runs ``session`` in ``window`` at ``fps`` control steps a second until it is done (or ``max_steps``).

    ``overlay(view, display_fps)`` gives the panel's lines for the view a step returned. Input is
    sampled and stepped every control step. Frames: with ``background`` (a renderer with ``snapshot()``
    and ``render(snapshot)``, e.g. ``MetaWorldEnv.frame_renderer()``) they are drawn in a background
    thread from the state at their start, and shown when ready; otherwise a frame is drawn in the loop
    only when at least twice its own cost has passed since the last one. Either way frames are dropped,
    control is not slowed. ``on_frame(window, n)`` is called after each frame shown (screenshots)."""
    if fps <= 0:
        raise IlkitError(f"--fps must be > 0, got {fps}")
    period = 1.0 / fps
    cost, last_frame, shown, steps, drawing = 0.0, -1e9, 0, 0, 0.0
    start = time.perf_counter()
    worker = FrameWorker(background) if background is not None else None
    try:
        while not session.done and (max_steps is None or steps < max_steps):
            t0 = time.perf_counter()
            view = session.step(window.poll())
            steps += 1
            frame = None
            if worker is not None:
                frame = worker.take()
                if frame is not None:
                    frame = session.decorate(frame)
                if not session.done:
                    worker.submit()
            elif t0 - last_frame >= 2.0 * cost or session.done:
                r0 = time.perf_counter()
                frame = session.display_frame()
                took = time.perf_counter() - r0
                cost, drawing = (0.7 * cost + 0.3 * took if shown else took), drawing + took
                last_frame = t0
            if frame is not None:
                window.show(frame, overlay(view, shown / max(time.perf_counter() - start, 1e-9)))
                shown += 1
                if on_frame is not None:
                    on_frame(window, shown)
            if hasattr(session, "display_fps"):
                session.display_fps = shown / max(time.perf_counter() - start, 1e-9)
            time.sleep(max(0.0, t0 + period - time.perf_counter()))
    finally:
        if worker is not None:
            worker.close()
            drawing = worker.seconds
    return DriveStats(control_steps=steps, frames_shown=shown, seconds=time.perf_counter() - start, frame_seconds=drawing)

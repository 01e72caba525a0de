"""HG-DAgger with a person: the learner drives in a window (or a web page: ``ui`` web, ``ilkit.collect.web``)
and the person takes over with a device.

    HumanSupervisor   the window, the device, the env's teleop mapping, the key table, the pacing
    HumanExpert       the expert protocol of ``ilkit.envs.experts``: the person's teleop action now
    HumanGate         the gate protocol of ``ilkit.algos.dagger.gates``: whether the person is in control

One env step, as ``GatedAgent`` runs it (it asks the expert before the gate, every step)::

    HumanExpert.act(obs)   the supervisor waits out the control period (``fps``), samples the input
                           once (one ``poll``), decides who is in control, draws the env's frame with
                           an overlay (dropped when drawing is slow), returns the person's action
    HumanGate.update(...)  reads who is in control from that same sample

Take-over control: Space (keyboard), mouse button 1, gamepad RB (``ilkit.collect.keys.INTERVENE_KEYS``).
Gate modes (``GATE_MODES``): ``hold``, the person drives while they hold it; ``toggle``, a press hands
control to the person and the next press hands it back. The stop key (Escape or q) or closing the
window raises ``OperatorStopped`` at once, before the step's action is taken: letting a learner act
can be unsafe. The pause key held (``p`` where Space takes over, else Space) holds the rollout.

``collect`` sits below ``algos``: nothing here knows the DAgger loop, which builds these three from
its config (``ilkit.algos.dagger.loop``).
"""

from __future__ import annotations

import time
from typing import Any, Callable, Protocol

import gymnasium as gym
import numpy as np

from ilkit.collect.devices import DEVICES, Device, InputState
from ilkit.collect.keys import INTERVENE_KEYS, KeyTable, key_table
from ilkit.collect.mapping import EnvMapping
from ilkit.collect.mappings import mapping_for
from ilkit.collect.web import DEFAULT_HOST, DEFAULT_PORT, UIS, open_screen
from ilkit.errors import IlkitError

GATE_MODES = ("hold", "toggle")
MAX_DEFAULT_FPS = 30.0


class OperatorStopped(IlkitError):
    """The person pressed the stop key or closed the window; ``reason`` says which."""

    def __init__(self, reason: str) -> None:
        super().__init__(f"the operator stopped the rollout ({reason})")
        self.reason = reason


class Screen(Protocol):
    """What the supervisor draws on and reads from: ``ilkit.collect.window.Window``, ``ilkit.collect.web.WebScreen``, or a test's fake."""

    def poll(self) -> InputState: ...

    def show(self, frame: np.ndarray, lines: list[str]) -> None: ...


def default_fps(env: gym.Env) -> float:
    """The env's own rate (``render_fps``, 10 where it names none), at most ``MAX_DEFAULT_FPS``."""
    return min(MAX_DEFAULT_FPS, float(env.metadata.get("render_fps") or 10))


class HumanSupervisor:
    """A person watching learner rollouts of env ``env_name`` and taking over with device ``device``.

    ``probe`` is an env of that name: the mapping's checks (a device the env refuses) and the key table
    (a collision) fail here, in one line, before any rollout. ``fps``: control steps a second (None:
    ``default_fps``). ``window``: a ``Screen``; None opens one sized to the first frame (and ``close``
    closes it): ``ui`` window, a ``collect.window.Window``; web, a ``collect.web.WebScreen`` served at
    ``host``:``port``, whose first sample waits for the page. ``attach(env)`` binds the env whose frames
    are shown; it must render ``rgb_array`` frames."""

    def __init__(self, env_name: str, probe: gym.Env, device: str = "keyboard", *, fps: float | None = None, mode: str = "hold",
                 window: Screen | None = None, title: str | None = None, scale: float | None = None, ui: str = "window",
                 host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
                 clock: Callable[[], float] = time.perf_counter, sleep: Callable[[float], None] = time.sleep) -> None:
        if device not in DEVICES:
            raise IlkitError(f"--device {device!r}: use {', '.join(DEVICES)}")
        if mode not in GATE_MODES:
            raise IlkitError(f"--gate-mode {mode!r}: use {' or '.join(GATE_MODES)}")
        self.fps = default_fps(probe) if fps is None else float(fps)
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise IlkitError(f"--fps must be > 0, got {fps}")
        mapping = mapping_for(env_name, probe)
        mapping.check("teleop", device)
        self.env_name, self.device_name, self.mode = env_name, device, mode
        self.device: Device = mapping.device(device, engage_key=INTERVENE_KEYS["keyboard"] if device == "keyboard" else None)
        self.keys: KeyTable = key_table(self.device.controls, device, gated=True)
        self.mapping: EnvMapping = mapping
        self.env: gym.Env | None = None
        self.window, self._owns_window = window, window is None
        self.title = title or f"ilkit dagger {env_name} - human gate - {device}"
        if ui not in UIS:
            raise IlkitError(f"gate.ui {ui!r}: use {' or '.join(UIS)}")
        self.scale, self.clock, self.sleep = scale, clock, sleep
        self.ui, self.host, self.port = ui, host, port
        self.round, self.rollout, self.rollouts = 0, 0, 0
        self.step = 0
        self.in_control = False
        self.takeovers_rollout = self.takeovers_round = 0
        self.samples = 0
        """Samples taken so far (one per env step): ``HumanGate`` checks it read this step's."""
        self.message = ""
        self._engaged_before = False  # the take-over control was held at the previous sample
        self._next = 0.0  # when the next sample is due
        self._cost, self._last_frame, self._frame = 0.0, -1e9, None
        self._started, self._shown = 0.0, 0

    # ---- the run's phases ----
    def attach(self, env: gym.Env) -> None:
        """Shows ``env`` from now on (the rollout env of a round; the mapping is rebound to it)."""
        self.env = env
        self.mapping = mapping_for(self.env_name, env)

    def begin_round(self, round_index: int, rollouts: int, done: int = 0) -> None:
        """Round ``round_index`` has ``rollouts`` rollouts, ``done`` of them already committed (a resume)."""
        self.round, self.rollouts, self.rollout = round_index, rollouts, done
        self.takeovers_round = 0
        self.message = ""

    def begin_rollout(self, seed: int | None = None) -> None:
        """A new rollout starts: the learner drives, the mapping forgets the last episode."""
        self.rollout += 1
        self.step = 0
        self.in_control = False
        self.takeovers_rollout = 0
        self.mapping.reset(None)
        self._started, self._shown = self.clock(), 0

    def release(self) -> None:
        """Hands control back to the learner (a toggle left on is switched off)."""
        self.in_control = False

    def note(self, message: str) -> None:
        """Shows ``message`` over the last frame drawn (e.g. while the next round trains)."""
        self.message = message
        if self._frame is not None and self.window is not None:
            self.window.show(self._frame, self.lines())

    def close(self) -> None:
        """Closes the window if this supervisor opened it."""
        if self._owns_window and self.window is not None and hasattr(self.window, "close"):
            self.window.close()
            self.window = None

    # ---- one env step ----
    def sample(self, obs: np.ndarray) -> np.ndarray:
        """Waits for the control step, reads the input once, decides who is in control, draws the frame;
        returns the (Da,) teleop action of the person's command at ``obs`` (as datasets store it).

        Raises ``OperatorStopped`` on the stop key or a closed window, before any action is returned."""
        if self.env is None:
            raise IlkitError("HumanSupervisor.sample: attach(env) first (the env whose frames the person sees)")
        inp = self._poll()
        while any(k in inp.held for k in self.keys.episode["pause"]):
            self._show(paused=True)
            inp = self._poll()
        cmd = self.device.poll(inp)
        intervene = self.keys.intervene
        pressed = (cmd.engaged and not self._engaged_before) or (intervene is not None and intervene in inp.pressed)
        self._engaged_before = cmd.engaged
        now = cmd.engaged if self.mode == "hold" else (self.in_control != pressed)
        if now and not self.in_control:
            self.takeovers_rollout += 1
            self.takeovers_round += 1
        self.in_control = bool(now)
        action = self.mapping.act("teleop", cmd, np.asarray(obs))
        self._show()
        self.step += 1
        self.samples += 1
        return action

    def _poll(self) -> InputState:
        """Sleeps until the next control step is due, then samples; stop key or closed window: ``OperatorStopped``."""
        now = self.clock()
        if self._next > now:
            self.sleep(self._next - now)
        self._next = max(self._next, now) + 1.0 / self.fps
        inp = self._screen().poll()
        if inp.closed:
            raise OperatorStopped("window closed")
        for key in inp.pressed:
            if self.keys.action(key) == "stop":
                raise OperatorStopped(f"stop key {key}")
        return inp

    def _screen(self, shape: tuple[int, int] | None = None) -> Screen:
        if self.window is None:
            if shape is None:
                shape = tuple(self._render().shape[:2])  # type: ignore[assignment]
            scale = self.scale if self.scale is not None else min(3.0, 720 / shape[0])  # as ``ilkit record`` sizes it
            self.window = open_screen(self.ui, self.title, shape, scale, host=self.host, port=self.port)  # type: ignore[arg-type]
        return self.window

    def _render(self) -> np.ndarray:
        assert self.env is not None
        frame = self.env.render()
        if frame is None:
            raise IlkitError(f"env {self.env_name!r} renders no frames: a human gate needs render_mode='rgb_array'")
        return self.mapping.display_frame(np.asarray(frame), "teleop")

    def _show(self, paused: bool = False) -> None:
        """Draws the frame unless the last one is too recent for its cost (as ``collect.window.drive`` does)."""
        t0 = self.clock()
        if not paused and t0 - self._last_frame < 2.0 * self._cost:
            return
        frame = self._render()
        self._screen(frame.shape[:2]).show(frame, self.lines(paused))
        took = self.clock() - t0
        self._cost = 0.7 * self._cost + 0.3 * took if self._shown else took
        self._last_frame, self._frame = t0, frame
        self._shown += 1

    def lines(self, paused: bool = False) -> list[str]:
        """The overlay: round and rollout, who is in control, take-overs so far, rates, then the keys."""
        who = "PAUSED" if paused else "PERSON in control" if self.in_control else "learner in control"
        elapsed = max(self.clock() - self._started, 1e-9)
        lines = [self.title, f"round {self.round}  rollout {self.rollout} of {self.rollouts}", f"!{who}",
                 f"step {self.step}   take-overs {self.takeovers_rollout} (round {self.takeovers_round})",
                 f"control {self.step / elapsed:4.1f} fps   display {self._shown / elapsed:4.1f} fps"]
        if self.message:
            lines.append("!" + self.message[:38])
        how = "hold" if self.mode == "hold" else "press: on/off"
        keys = [("take over", f"{self.keys.intervene} ({how})"), ("stop", " or ".join(self.keys.episode["stop"])),
                ("pause", f"{self.keys.episode['pause'][0]} (hold)"), *self.keys.controls.items()]
        width = max(len(n) for n, _ in keys)
        return lines + [""] + [f"{n:<{width}}  {k}" for n, k in keys]


class HumanExpert:
    """The person as an expert (``ilkit.envs.experts.Expert``): ``act(obs)`` samples the supervisor once and
    returns the teleop action of the person's command; ``reset`` starts a new rollout on it."""

    kind = "human"

    def __init__(self, supervisor: HumanSupervisor) -> None:
        self.supervisor = supervisor
        self.interface = supervisor.device_name
        self.name = f"human-{supervisor.device_name}"

    def reset(self, *, seed: int | None = None) -> None:
        self.supervisor.begin_rollout(seed)

    def act(self, obs: np.ndarray) -> Any:
        return self.supervisor.sample(obs)


class HumanGate:
    """The person's take-over control as a gate (``ilkit.algos.dagger.gates.Gate``): ``update`` is True
    while the person holds it (hold mode) or has toggled it on (toggle mode), read from the sample that
    ``HumanExpert.act`` took at this step; a RuntimeError if none was taken since the last update."""

    def __init__(self, supervisor: HumanSupervisor) -> None:
        self.supervisor = supervisor
        self._read = supervisor.samples

    def reset(self) -> None:
        self.supervisor.release()
        self._read = self.supervisor.samples

    def update(self, obs: np.ndarray, learner_action: np.ndarray, expert_action: np.ndarray) -> bool:
        if self.supervisor.samples == self._read:
            raise RuntimeError("HumanGate.update before this step's HumanExpert.act: ask the expert first, as GatedAgent does")
        self._read = self.supervisor.samples
        return self.supervisor.in_control

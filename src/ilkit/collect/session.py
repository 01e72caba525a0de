"""The recording session: the episode flow of a person recording demonstrations, without any UI.

One ``step(InputState)`` per control step. Phases::

    reset      the episode's env is reset (seed = first seed + the dataset's episode count); nothing is
               recorded; the first motion (or grab, or the save key) starts recording
    recording  each step: device -> command -> mapping -> env action -> env.step, all recorded
    paused     the pause key is held: nothing steps, nothing is recorded
    review     the env ended the episode without success (a crash, the step limit): save (as a failure
               unless marked) or discard
    done       the stop key, the window closed, or the episodes asked for are saved

Episode keys (``ilkit.collect.keys``): save, discard (redo the same seed), stop (the episode in progress
is not saved), pause (held), success / failure marks. An env's success ends and saves the episode at
once (``end_on_success``). Every saved episode goes through ``Dataset.add_episode`` (atomic: a crash or
a closed window loses at most the episode in progress) with its source, interface, success, seed and
tags: mode, device, operator, control and display fps achieved, input-to-action latency, the keys that
ended it and the discarded attempts before it.

The window (``ilkit.collect.window``) and synthetic operators (``ilkit.collect.operators``) drive the
same session, so what a test or a model records goes through this code.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from ilkit.collect.devices import Device, InputState
from ilkit.collect.keys import KeyTable
from ilkit.collect.mapping import EnvMapping
from ilkit.data.dataset import Dataset
from ilkit.data.schema import IMAGE  # the camera column, when frames are recorded (``record_frames``)
from ilkit.envs.spaces import to_env_action
from ilkit.errors import IlkitError

PHASES = ("reset", "recording", "paused", "review", "done")


@dataclass
class _Episode:
    seed: int
    obs: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    terminated: list[bool] = field(default_factory=list)
    truncated: list[bool] = field(default_factory=list)
    frames: list[np.ndarray] = field(default_factory=list)
    latencies: list[float] = field(default_factory=list)
    started_at: float | None = None
    paused_s: float = 0.0
    mark: bool | None = None
    env_success: bool | None = None
    end_reason: str = ""


@dataclass
class View:
    """What a window shows after a step."""

    phase: str
    episode: int
    """1-based number of the episode in front of the person, counted from the start of the recording."""
    episodes: int
    saved: int
    elapsed_s: float
    fps: float
    mark: bool | None
    message: str
    steps: int


class RecordSession:
    """Records up to ``episodes`` episodes of ``env`` into ``dataset`` from a person (or a model) at ``device``.

    ``seed``: the first episode seed; episode i of the dataset uses ``seed + i``, so a resumed dataset goes
    on where it stopped. ``interface`` and ``source`` go into each episode's metadata (a person: source
    ``human``; a synthetic operator: ``expert``). ``redo_discarded``: a discarded episode is redone on its
    seed (a person's redo); False moves on to the next seed (a synthetic operator, whose failures on a
    seed would repeat). ``record_frames``: also store the camera frame of every
    step (``observation.image``, which the dataset must declare), with the person's hand in view while
    they drag. ``clock`` is injectable for tests."""

    def __init__(self, env: gym.Env, mapping: EnvMapping, device: Device, dataset: Dataset, keys: KeyTable, *, mode: str,
                 episodes: int, seed: int = 0, operator: str = "", interface: str, source: str = "human",
                 end_on_success: bool = True, record_frames: bool = False, redo_discarded: bool = True, extra_tags: dict[str, Any] | None = None,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        if episodes < 1:
            raise IlkitError(f"--episodes must be >= 1, got {episodes}")
        if record_frames and IMAGE not in dataset.info.features:
            raise IlkitError(f"dataset {dataset.root} has no {IMAGE!r} feature; record frames into a new --out")
        self.env, self.mapping, self.device, self.dataset, self.keys = env, mapping, device, dataset, keys
        self.mode, self.episodes, self.seed, self.operator = mode, int(episodes), int(seed), operator
        self.interface, self.source, self.end_on_success = interface, source, bool(end_on_success)
        self.record_frames, self.extra_tags, self.clock = record_frames, dict(extra_tags or {}), clock
        self.redo_discarded = redo_discarded
        self.skipped = 0  # discarded seeds not redone (``redo_discarded=False``)
        self.saved = 0
        self.discarded = 0
        self.attempts = 0  # discarded attempts at the current episode
        self.phase = "reset"
        self.message = ""
        self._last_clock = 0.0
        self.display_fps: float | None = None  # set by the window's loop (``ilkit.collect.window.drive``)
        self.ep = self._new_episode()

    # ---- the flow ----
    @property
    def done(self) -> bool:
        return self.phase == "done"

    def _new_episode(self) -> _Episode:
        ep = _Episode(seed=self.seed + len(self.dataset) + self.skipped)
        self.obs, _ = self.env.reset(seed=ep.seed)
        self.mapping.reset(self.obs)
        self.phase = "reset"
        return ep

    def step(self, inp: InputState) -> View:
        """Advances one control step on ``inp``; returns what to show."""
        if self.done:
            return self.view()
        if inp.closed:
            self.stop("window closed")
            return self.view()
        for key in inp.pressed:
            action = self.keys.action(key)
            if action is not None:
                self._episode_key(action, key)
                if self.done:
                    return self.view()
        cmd = self.device.poll(inp)
        paused = any(k in inp.held for k in self.keys.episode["pause"])
        if self.phase == "reset" and self.mapping.started(self.mode, cmd, self.obs):
            self._start()
        if self.phase in ("recording", "paused"):
            now = self.clock()
            if self.phase == "paused":
                self.ep.paused_s += now - self._last_clock
            self._last_clock = now
            self.phase = "paused" if paused else "recording"
        if self.phase == "recording":
            self._env_step(self.mapping.act(self.mode, cmd, self.obs), inp)
        return self.view()

    def _start(self) -> None:
        self.phase = "recording"
        self.ep.started_at = self._last_clock = self.clock()
        self.message = ""

    def _episode_key(self, action: str, key: str) -> None:
        if action == "stop":
            self.stop(f"stopped ({key})")
        elif action == "discard":
            if self.phase in ("recording", "paused", "review") and self.ep.actions:
                self.discarded += 1
                self.attempts += 1
                self.skipped += 0 if self.redo_discarded else 1
            self.message = f"discarded ({key}): redo the episode" if self.redo_discarded else f"discarded ({key})"
            self.ep = self._new_episode()
        elif action == "save":
            if self.phase == "reset":
                self._start()
            elif self.ep.actions:
                self._save(f"save:{key}")
        elif action in ("success", "failure") and self.phase != "reset":
            self.ep.mark = action == "success"
            self.message = f"marked {action} ({key})"

    def stop(self, why: str) -> None:
        """Ends the session; the episode in progress is not saved."""
        self.phase = "done"
        self.message = why + (f"; the episode in progress ({len(self.ep.actions)} steps) was not saved" if self.ep.actions else "")

    def _env_step(self, action: np.ndarray, inp: InputState) -> None:
        ep = self.ep
        if self.record_frames:
            ep.frames.append(self.camera_frame())
        obs = self.obs
        nxt, reward, terminated, truncated, info = self.env.step(to_env_action(action, self.env.action_space))
        ep.latencies.append(max(0.0, self.clock() - inp.time) if inp.time else 0.0)
        ep.obs.append(np.asarray(obs))
        ep.actions.append(np.asarray(action))
        ep.rewards.append(float(reward))
        ep.terminated.append(bool(terminated))
        ep.truncated.append(bool(truncated))
        self.obs = nxt
        if "is_success" in info:
            ep.env_success = bool(info["is_success"])
        if ep.env_success and self.end_on_success:
            self._save("env:success")
        elif terminated or truncated:
            ep.end_reason = "step limit" if truncated and not terminated else "ended"
            self.phase = "review"
            self.message = f"episode {ep.end_reason} without success: {self.keys.episode['save'][0]} saves it, {self.keys.episode['discard'][0]} redoes it"

    def _save(self, end_key: str) -> None:
        ep = self.ep
        if ep.mark is not None:
            success: bool | None = ep.mark
        else:
            success = ep.env_success if ep.env_success is not None else None
            if self.phase == "review" and success is None:
                success = False
        wall = max(1e-9, self.clock() - (ep.started_at or self.clock()) - ep.paused_s)
        tags = {"mode": self.mode, "device": self.device.name, "operator": self.operator, "fps": len(ep.actions) / wall, "display_fps": self.display_fps,
                "latency_ms": 1000.0 * float(np.mean(ep.latencies)) if ep.latencies else 0.0,
                "end_keys": [end_key] + (["mark:success" if ep.mark else "mark:failure"] if ep.mark is not None else []),
                "discarded_attempts": self.attempts, "gain": float(getattr(self.device, "gain", 1.0)), **self.extra_tags}
        extra = {IMAGE: np.stack(ep.frames)} if self.record_frames else None
        self.dataset.add_episode(np.stack(ep.obs), np.stack(ep.actions), np.array(ep.rewards), np.array(ep.terminated),
                                 np.array(ep.truncated), source=self.source, interface=self.interface, success=success, seed=ep.seed,
                                 tags=tags, extra=extra)
        self.saved += 1
        self.attempts = 0
        self.message = f"saved episode {len(self.dataset) - 1} ({len(ep.actions)} steps, {'success' if success else 'failure' if success is False else 'no success signal'})"
        if self.saved >= self.episodes:
            self.phase = "done"
        else:
            self.ep = self._new_episode()

    # ---- what to show ----
    def camera_frame(self) -> np.ndarray:
        """The env's frame as a camera records it (the person's hand in view while dragging)."""
        frame = self.env.render()
        if frame is None:
            raise IlkitError("the env renders no frames (render_mode='rgb_array' is needed to record or show it)")
        return self.mapping.camera_frame(np.asarray(frame), self.mode)

    def display_frame(self) -> np.ndarray:
        """The env's frame as the person sees it (the hand in view, the puppet's leader drawn)."""
        frame = self.env.render()
        if frame is None:
            raise IlkitError("the env renders no frames (render_mode='rgb_array' is needed to record or show it)")
        return self.decorate(np.asarray(frame))

    def decorate(self, frame: np.ndarray) -> np.ndarray:
        """``frame`` (rendered now or from a recent snapshot) with what the person sees drawn over it."""
        return self.mapping.display_frame(frame, self.mode)

    def view(self) -> View:
        ep = self.ep
        elapsed = (self.clock() - ep.started_at - ep.paused_s) if ep.started_at is not None and self.phase != "done" else 0.0
        fps = len(ep.actions) / elapsed if elapsed > 0 else 0.0
        return View(phase=self.phase, episode=min(self.saved + 1, self.episodes), episodes=self.episodes, saved=self.saved,
                    elapsed_s=elapsed, fps=fps, mark=ep.mark, message=self.message, steps=len(ep.actions))

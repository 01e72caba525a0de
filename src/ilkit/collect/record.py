"""``ilkit record``: a person records demonstrations in a window (teleop, kinesthetic or puppet).

``record(cfg)`` builds the env (rendering), its mapping and the device, creates the dataset (or, with
``resume``, appends to it: episode seeds go on from its episode count, and ``episodes`` means that many
more), opens the window (``ui`` window: pygame; web: the same recorder as a local web page,
``ilkit.collect.web``) and drives a ``RecordSession`` until it is done. ``key_table_for`` is the table
``--keys`` prints.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ilkit.collect.human import default_fps
from ilkit.collect.keys import KeyTable, key_table
from ilkit.collect.mapping import EnvMapping
from ilkit.collect.mappings import mapping_for
from ilkit.collect.recorder import dataset_info_for
from ilkit.collect.session import IMAGE, RecordSession, View
from ilkit.collect.web import DEFAULT_HOST, DEFAULT_PORT, UIS, open_screen
from ilkit.data.dataset import Dataset
from ilkit.data.schema import Feature
from ilkit.envs.registry import make_env
from ilkit.errors import IlkitError

INTERFACE_OF_MODE = {"kinesthetic": "kinesthetic", "puppet": "puppet"}
"""A mode's dataset interface; teleop records the device's name (keyboard, mouse, gamepad)."""


@dataclass
class RecordConfig:
    """``ilkit record``'s settings."""

    env: str = "fork"
    """ENV name (one with a teleop mapping: fork, fork-discrete, pusht, lunarlander[-continuous], metaworld/<task>)."""
    mode: str = "teleop"
    """teleop, kinesthetic (drag the agent with the mouse) or puppet (move a leader the agent follows)."""
    device: str = "keyboard"
    """keyboard, mouse or gamepad."""
    episodes: int = 10
    """Episodes to save (with ``resume``: that many more)."""
    seed: int = 0
    """Episode i of the dataset uses env seed seed + i."""
    operator: str = ""
    """Who records (stored with every episode)."""
    fps: float | None = None
    """Control steps a second (default: the env's rate, at most 30)."""
    scale: float | None = None
    """Window pixels per frame pixel (default: the frame about 720 pixels tall, at most 3 times its size)."""
    end_on_success: bool = True
    """The env's success ends and saves the episode at once."""
    record_frames: bool = False
    """Also store every step's camera frame (``observation.image``; the person's hand in view while dragging)."""
    resume: bool = False
    """Append to an existing dataset at ``--out``."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Env options (``--env-kwargs k=v``), e.g. ``size=96`` for a smaller Meta-World render."""
    ui: str = "window"
    """``window`` (pygame) or ``web`` (a local web page: frames to the browser, its keyboard, mouse and gamepad back)."""
    host: str = DEFAULT_HOST
    """``ui`` web: the address served; any but a loopback one needs the token printed in the URL."""
    port: int = DEFAULT_PORT
    """``ui`` web: the port served (0: a free one)."""

    def __post_init__(self) -> None:
        if self.ui not in UIS:
            raise IlkitError(f"ui {self.ui!r}: use {' or '.join(UIS)}")
        if not (isinstance(self.port, int) and 0 <= self.port <= 65535):
            raise IlkitError(f"port {self.port!r}: use 0 (a free port) to 65535")
        if not self.host:
            raise IlkitError("host is empty: use 127.0.0.1 (this machine only) or an address of this machine")


def window_scale(frame_height: int) -> float:
    """Window pixels per frame pixel: the frame about 720 pixels tall, at most 3 times its size."""
    return min(3.0, 720 / frame_height)


def interface_of(mode: str, device: str) -> str:
    return INTERFACE_OF_MODE.get(mode, device)


def setup(cfg: RecordConfig, *, connected: bool = True) -> tuple[Any, EnvMapping, Any, KeyTable]:
    """The env (rgb_array), its mapping, the device and the key table for ``cfg``; one-line errors for a
    mode or device the env refuses, and (``connected``) for a gamepad that is not plugged in."""
    env = make_env(cfg.env, render_mode="rgb_array", **cfg.env_kwargs)
    mapping = mapping_for(cfg.env, env)
    mapping.check(cfg.mode, cfg.device)
    if cfg.device == "gamepad" and connected:
        from ilkit.collect.devices import require_gamepad

        require_gamepad()
    device = mapping.device(cfg.device)
    return env, mapping, device, key_table(device.controls, cfg.device)


def key_table_for(env_name: str, device: str, mode: str = "teleop", *, gated: bool = False,
                  env_kwargs: dict[str, Any] | None = None) -> KeyTable:
    """The key table of ``env_name`` at ``device`` (``gated``: HG-DAgger's, with the take-over control)."""
    env = make_env(env_name, **(env_kwargs or {}))
    try:
        mapping = mapping_for(env_name, env)
        mapping.check(mode, device)
        engage = "space" if gated and device == "keyboard" else None
        return key_table(mapping.device(device, engage_key=engage).controls, device, gated=gated)
    finally:
        env.close()


def open_dataset(cfg: RecordConfig, out: str | Path, env: Any) -> Dataset:
    """A new dataset at ``out`` (or, with ``resume``, the existing one, whose schema must match)."""
    out = Path(out)
    info = dataset_info_for(cfg.env, env, cfg.env_kwargs)
    if cfg.record_frames:
        env.reset(seed=cfg.seed)
        frame = env.render()
        info.features[IMAGE] = Feature("uint8", tuple(frame.shape), codec="zstd")
    exists = (out / "meta" / "info.json").is_file()
    if exists and not cfg.resume:
        raise IlkitError(f"--out {out} already holds a dataset: add --resume to append to it, or choose another --out")
    if not exists and cfg.resume:
        raise IlkitError(f"--resume: no dataset at {out} to append to (drop --resume to create one)")
    return Dataset.create(out, info, exist_ok=cfg.resume)


def overlay_lines(view: View, keys: KeyTable, display_fps: float, title: str) -> list[str]:
    """The window panel: episode n of N, the phase, time, fps, the last message, then the key help."""
    phase = {"reset": "RESETTING (move to start)", "recording": "RECORDING", "paused": "PAUSED", "review": "ENDED: save or redo",
             "done": "DONE"}[view.phase]
    mark = "" if view.mark is None else f"  marked {'success' if view.mark else 'failure'}"
    lines = [title, f"episode {view.episode} of {view.episodes}  (saved {view.saved})", f"!{phase}{mark}",
             f"time {view.elapsed_s:5.1f} s   steps {view.steps}", f"control {view.fps:4.1f} fps   display {display_fps:4.1f} fps"]
    if view.message:
        lines.append("!" + view.message[:38])
    return lines + [""] + [f"{name}\t{key}" for name, key in keys.rows()]


def background_renderer(env: Any) -> Any:
    """The env's snapshot renderer (``frame_renderer()``, MuJoCo envs) for drawing off the control loop, else None."""
    make = getattr(env, "frame_renderer", None)
    return make() if callable(make) else None


@dataclass
class RecordReport:
    dataset: Path
    saved: int
    discarded: int
    episodes_in_dataset: int
    control_fps: float
    display_fps: float
    message: str


def record(cfg: RecordConfig, out: str | Path, *, screenshot: str | Path | None = None, max_steps: int | None = None) -> RecordReport:
    """Opens the recorder window and records until ``cfg.episodes`` are saved or the person stops.

    ``screenshot``: save the window as an image after its first frames (docs, tests). ``max_steps``
    bounds the control steps (tests)."""
    from ilkit.collect.window import drive

    env, mapping, device, keys = setup(cfg, connected=cfg.ui == "window")  # web: the gamepad is the browser's
    ds = open_dataset(cfg, out, env)
    fps = cfg.fps if cfg.fps is not None else default_fps(env)
    session = RecordSession(env, mapping, device, ds, keys, mode=cfg.mode, episodes=cfg.episodes, seed=cfg.seed,
                            operator=cfg.operator, interface=interface_of(cfg.mode, cfg.device), source="human",
                            end_on_success=cfg.end_on_success, record_frames=cfg.record_frames)
    frame = session.display_frame()
    title = f"ilkit record {cfg.env} - {cfg.mode} - {cfg.device}"
    scale = cfg.scale if cfg.scale is not None else window_scale(frame.shape[0])
    window = open_screen(cfg.ui, title, frame.shape[:2], scale, host=cfg.host, port=cfg.port)

    shots = []

    def shot(w: Any, n: int) -> None:
        if screenshot is not None and n == 5:
            shots.append(w.save(screenshot))

    try:
        if cfg.ui == "web":
            window.wait_for_page()  # the rates reported start when the person can see the recorder
        stats = drive(session, window, fps, lambda view, dfps: overlay_lines(view, keys, dfps, title), max_steps=max_steps, on_frame=shot,
                      background=background_renderer(env))
        if screenshot is not None and not shots:  # fewer than 5 frames: the last one
            window.save(screenshot)
    finally:
        window.close()
        env.close()
    return RecordReport(dataset=Path(out), saved=session.saved, discarded=session.discarded, episodes_in_dataset=len(ds),
                        control_fps=stats.control_fps, display_fps=stats.display_fps, message=session.message)

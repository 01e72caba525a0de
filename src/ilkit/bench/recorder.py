"""``ilkit bench recorder``: the frame rates a person gets in the recorder window, per env and render size.

Per (env, render size): open the recorder's window, let a synthetic keyboard operator drive the env's
expert through it for ``seconds`` at the recorder's control rate, through ``ilkit.collect.window.drive``
(input every step, frames dropped when rendering is slow), and report the control rate reached, the
frames shown a second, and what a frame costs (render + draw). Run it under Xvfb (``xvfb-run``) or a
desktop for a real window; under ``SDL_VIDEODRIVER=dummy`` it measures rendering without a display.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ilkit.collect.operators import OPERATORS, SyntheticOperator
from ilkit.collect.human import default_fps
from ilkit.collect.record import RecordConfig, background_renderer, open_dataset, overlay_lines, setup, window_scale
from ilkit.collect.session import RecordSession
from ilkit.collect.window import Window, drive
from ilkit.envs.registry import make_expert
from ilkit.errors import IlkitError
from ilkit.eval.report import table

COLUMNS = ["env", "size", "target_fps", "control_fps", "display_fps", "frame_ms"]


@dataclass
class RecorderConfig:
    """What one ``ilkit bench recorder`` run measures."""

    envs: list[str] = field(default_factory=lambda: ["fork", "metaworld/push-v3"])
    """ENV names with a scripted expert and a teleop mapping."""
    sizes: dict[str, list[int]] = field(default_factory=lambda: {"metaworld/push-v3": [96, 128, 160, 224]})
    """Render sizes (``size`` env option) to measure per env; an env not listed runs at its default."""
    seconds: float = 10.0
    """Wall time per row."""

    def __post_init__(self) -> None:
        if self.seconds <= 0:
            raise IlkitError(f"bench recorder: seconds must be > 0, got {self.seconds}")


class _Operated:
    """The window, but its input comes from a synthetic operator (the window's own events are still pumped)."""

    def __init__(self, window: Window, operator: SyntheticOperator) -> None:
        self.window, self.operator = window, operator

    def poll(self) -> Any:
        self.window.poll()
        return self.operator.input()

    def show(self, frame: Any, lines: list[str]) -> None:
        self.window.show(frame, lines)


def measure(env_name: str, size: int | None, seconds: float) -> dict[str, Any]:
    """One row: the rates reached in ``seconds`` of keyboard teleop of ``env_name`` at render ``size``."""
    kwargs = {} if size is None else {"size": int(size)}
    cfg = RecordConfig(env=env_name, episodes=1_000_000, env_kwargs=kwargs)
    env, mapping, device, keys = setup(cfg)
    fps = default_fps(env)
    with tempfile.TemporaryDirectory() as tmp:
        ds = open_dataset(cfg, Path(tmp) / "d", env)
        session = RecordSession(env, mapping, device, ds, keys, mode="teleop", episodes=cfg.episodes, interface="keyboard",
                                source="expert", redo_discarded=False)
        operator = SyntheticOperator(session, make_expert(env_name, env), OPERATORS["keyboard"], fps=fps)
        frame = session.display_frame()
        window = Window(f"ilkit bench recorder {env_name}", frame.shape[:2], scale=window_scale(frame.shape[0]))
        try:
            stats = drive(session, _Operated(window, operator), fps, lambda view, dfps: overlay_lines(view, keys, dfps, env_name),
                          max_steps=max(1, int(seconds * fps)), background=background_renderer(env))
        finally:
            window.close()
            env.close()
    return {"env": env_name, "size": size if size is not None else frame.shape[0], "target_fps": fps,
            "control_fps": stats.control_fps, "display_fps": stats.display_fps, "frame_ms": stats.frame_ms,
            "frame_shape": list(frame.shape[:2]), "steps": stats.control_steps}


def run_recorder(cfg: RecorderConfig) -> list[dict[str, Any]]:
    rows = []
    for env in cfg.envs:
        for size in cfg.sizes.get(env, [None]):
            rows.append(measure(env, size, cfg.seconds))
    return rows


def render_text(rows: list[dict[str, Any]]) -> str:
    return "bench recorder: keyboard teleop in the recorder window\n" + table(rows, COLUMNS)

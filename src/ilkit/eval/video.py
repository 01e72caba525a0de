"""Videos of evaluation episodes (mp4 through imageio-ffmpeg, or gif)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ilkit.errors import IlkitError


VIDEO_SUFFIXES = (".mp4", ".gif")


def check_video_path(path: str | Path) -> Path:
    """``path`` as a Path if ``save_video`` can write it (checked before any work), else a one-line error."""
    path = Path(path)
    if path.suffix not in VIDEO_SUFFIXES:
        raise IlkitError(f"--video {path}: use a .mp4 or .gif path")
    return path


def save_video(episodes: Sequence[Sequence[np.ndarray]], path: str | Path, fps: float = 10) -> Path:
    """Writes the frames of several episodes one after another (a short black gap between them)."""
    import imageio.v2 as imageio

    path = check_video_path(path)
    frames = [f for ep in episodes for f in list(ep) + [np.zeros_like(ep[-1])] * 3 if len(ep)]
    if not frames:
        raise IlkitError("no frames were rendered (does the env support render_mode='rgb_array'?)")
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix == ".gif":
        imageio.mimsave(path, frames, duration=1000 / fps, loop=0)
    else:
        h, w = frames[0].shape[:2]
        frames = [np.pad(f, ((0, (16 - h % 16) % 16), (0, (16 - w % 16) % 16), (0, 0))) for f in frames]
        imageio.mimsave(path, frames, fps=fps, macro_block_size=16)
    return path

"""Where things are in a built-in env's render frames: world coordinates <-> pixels.

A teleop window shows ``env.render()`` frames (``render_mode="rgb_array"``, shape ``(H, W, 3)``) and
needs to turn the mouse into a world target, or to draw the agent's world position on the frame.
``frame_geometry(env)`` gives that map for the env families that have one:

- ``fork``, ``fork-discrete``: world (x, y) of the road (D = 2); ``draw_fork``'s picture, y up the frame.
- ``pusht``: gym-pusht's 512 x 512 table (D = 2); ``size`` x ``size`` frames, y down the frame (no flip).
- ``metaworld/<task>``: xyz metres (D = 3); a pinhole projection through the env's camera (``corner2``),
  turned by 180 degrees as ``MetaWorldEnv.render`` turns them; pixels back to the world on a horizontal plane.

Pixels are ``(u, v)`` = (column, row), origin top-left, as floats whose integer values are pixel
centres: ``frame[round(v), round(u)]`` is the pixel under a point, and a pixel spans +-0.5 around its
centre. A window showing the frame scaled by ``s`` maps its pixel ``(mx, my)`` to
``((mx + 0.5) / s - 0.5, (my + 0.5) / s - 0.5)``.

The geometry is that of the frame the adapter's ``render()`` returns; a wrapper above the adapter that
changes frames (resizes, crops) is not seen.
"""

from __future__ import annotations

from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from ilkit.envs.fork import LENGTH, ROAD_HALF_WIDTH, ForkEnv
from ilkit.envs.metaworld import MetaWorldEnv
from ilkit.envs.pusht import PushTEnv
from ilkit.envs.render import MARGIN, PX, fork_frame_shape, fork_pixel
from ilkit.errors import IlkitError

PUSHT_TABLE = 512
"""Side of gym-pusht's table in its world units: it draws the table on a 512 x 512 surface, one unit a pixel."""


class FrameGeometry(Protocol):
    """Maps between the env's world coordinates and pixels (column u, row v; origin top-left; integers at
    pixel centres) of its ``rgb_array`` render frames of shape ``(H, W, 3)``."""

    frame_shape: tuple[int, int]
    """(H, W) of the frames ``render()`` returns."""

    def to_pixel(self, world: np.ndarray) -> np.ndarray:
        """World points ``(..., D)`` -> float pixels ``(..., 2)`` as (u, v); points may lie outside the frame."""
        ...

    def to_world(self, pixel: np.ndarray, **plane: Any) -> np.ndarray:
        """Pixels ``(..., 2)`` as (u, v) -> world points ``(..., D)``; ``plane`` fixes what a pixel leaves open
        (Meta-World's height ``z``); 2-D envs take none."""
        ...


def _points(a: Any, dim: int, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.ndim == 0 or a.shape[-1] != dim:
        raise IlkitError(f"frame geometry: {what} must have shape (..., {dim}), got {a.shape}")
    return a


def _no_plane(plane: dict[str, Any], env: str) -> None:
    if plane:
        raise IlkitError(f"frame geometry of {env}: a pixel is already a world point, drop {', '.join(sorted(plane))}")


class ForkGeometry:
    """Fork's top-down picture (``ilkit.envs.render.draw_fork``): world (x, y) of the road, D = 2.

    x grows to the right, y grows up the frame; the map is affine, so ``to_world`` inverts ``to_pixel`` exactly.
    """

    def __init__(self, half_width: float = ROAD_HALF_WIDTH, length: float = LENGTH) -> None:
        self.half_width, self.length = float(half_width), float(length)
        self.frame_shape = fork_frame_shape(self.half_width, self.length)

    def to_pixel(self, world: np.ndarray) -> np.ndarray:
        """Road points ``(..., 2)`` as (x, y) -> pixels ``(..., 2)`` as (u, v)."""
        p = _points(world, 2, "world")
        return np.stack(fork_pixel(p[..., 0], p[..., 1], self.half_width, self.length), axis=-1)

    def to_world(self, pixel: np.ndarray, **plane: Any) -> np.ndarray:
        """Pixels ``(..., 2)`` as (u, v) -> road points ``(..., 2)`` as (x, y); no ``plane``."""
        _no_plane(plane, "fork")
        q = _points(pixel, 2, "pixel")
        return np.stack([q[..., 0] / PX - self.half_width - MARGIN, self.length + MARGIN - q[..., 1] / PX], axis=-1)


class PushTGeometry:
    """gym-pusht's frames: world = its table coordinates (the agent's ``obs[0:2]``, the action's target), D = 2.

    gym-pusht draws the table with pygame one unit a pixel and y down (pymunk's ``positive_y_is_up`` is
    off, so no flip), then resizes the 512 x 512 surface to ``(W, H)`` with ``cv2.resize``. The map is
    that resize: ``u = (x + 0.5) * W / 512 - 0.5`` (pixel centres stay centres), ``v`` likewise with y and H.
    """

    def __init__(self, width: int, height: int) -> None:
        self.frame_shape = (int(height), int(width))
        self._scale = np.array([width, height], dtype=np.float64) / PUSHT_TABLE

    def to_pixel(self, world: np.ndarray) -> np.ndarray:
        """Table points ``(..., 2)`` as (x, y) -> pixels ``(..., 2)`` as (u, v)."""
        return (_points(world, 2, "world") + 0.5) * self._scale - 0.5

    def to_world(self, pixel: np.ndarray, **plane: Any) -> np.ndarray:
        """Pixels ``(..., 2)`` as (u, v) -> table points ``(..., 2)`` as (x, y); no ``plane``."""
        _no_plane(plane, "pusht")
        return (_points(pixel, 2, "pixel") + 0.5) / self._scale - 0.5


class MetaWorldGeometry:
    """Meta-World frames: world = xyz metres, D = 3; a pinhole projection through the env's MuJoCo camera.

    MuJoCo's camera looks along -z of its frame with y up, focal length ``f = (H / 2) / tan(fovy / 2)``
    pixels. Gymnasium's renderer returns that picture with the camera's +y up the frame, and
    ``MetaWorldEnv.render`` turns it by 180 degrees (``corner2`` is mounted upside down), so here ``v`` grows
    with the camera's +y and ``u`` against its +x. The camera's pose is read from the live simulation at
    every call.
    """

    def __init__(self, env: MetaWorldEnv) -> None:
        self._base = env.unwrapped
        renderer = self._base.mujoco_renderer
        self._cam = int(renderer.camera_id)
        if self._cam < 0:
            raise IlkitError("frame geometry of metaworld: the env renders from the free camera; pass camera=<a named one>")
        if np.any(self._base.model.cam_sensorsize[self._cam] > 0):
            raise IlkitError("frame geometry of metaworld: the camera sets a sensor size; only fovy cameras are mapped")
        self.frame_shape = (int(renderer.height), int(renderer.width))

    def _camera(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Camera position (3,), rotation (3, 3) whose columns are the camera's axes in the world, focal length."""
        model, data = self._base.model, self._base.data
        f = (self.frame_shape[0] / 2) / np.tan(np.radians(float(model.cam_fovy[self._cam])) / 2)
        return data.cam_xpos[self._cam].copy(), data.cam_xmat[self._cam].reshape(3, 3).copy(), f

    def to_pixel(self, world: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` in metres -> pixels ``(..., 2)`` as (u, v); NaN for points not in front of the camera."""
        centre, rot, f = self._camera()
        h, w = self.frame_shape
        cam = (_points(world, 3, "world") - centre) @ rot  # (..., 3) in the camera's frame
        depth = -cam[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.stack([w / 2 - 0.5 - f * cam[..., 0] / depth, h / 2 - 0.5 + f * cam[..., 1] / depth], axis=-1)
        return np.where((depth > 0)[..., None], uv, np.nan)

    def to_world(self, pixel: np.ndarray, *, z: float | np.ndarray | None = None) -> np.ndarray:
        """Pixels ``(..., 2)`` -> world points ``(..., 3)`` where each pixel's ray meets the horizontal plane at
        height ``z`` (metres; a float or an array broadcast against ``(...)``; None: the hand's height now).
        NaN where the plane is behind the camera or parallel to the ray."""
        q = _points(pixel, 2, "pixel")
        height = np.asarray(self._base.get_endeff_pos()[2] if z is None else z, dtype=np.float64)
        centre, rot, f = self._camera()
        h, w = self.frame_shape
        ray = np.stack([((w / 2 - 0.5) - q[..., 0]) / f, (q[..., 1] - (h / 2 - 0.5)) / f, -np.ones(q.shape[:-1])], axis=-1)
        ray = ray @ rot.T  # (..., 3) in the world
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (height - centre[2]) / ray[..., 2]
        t = np.where(t > 0, t, np.nan)
        return centre + t[..., None] * ray


def frame_geometry(env: gym.Env) -> FrameGeometry:
    """The frame geometry of ``env``'s renders, found by walking its wrappers down to a built-in adapter or env.

    Raises IlkitError for an env without one (only fork, pusht and metaworld/<task> are mapped).
    """
    layer: Any = env
    while True:
        if isinstance(layer, MetaWorldEnv):
            return MetaWorldGeometry(layer)
        if isinstance(layer, PushTEnv):
            base = layer.unwrapped
            return PushTGeometry(base.visualization_width, base.visualization_height)
        if isinstance(layer, ForkEnv):
            return ForkGeometry()
        if not isinstance(layer, gym.Wrapper):
            break
        layer = layer.env
    raise IlkitError(f"env {type(env.unwrapped).__name__} has no frame geometry: "
                     "only fork, pusht and metaworld/<task> renders are mapped")

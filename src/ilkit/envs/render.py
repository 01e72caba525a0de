"""Small numpy rasterizer for the built-in 2-D envs (no display, no pygame needed)."""

from __future__ import annotations

import numpy as np

PX = 40  # pixels per world unit
MARGIN = 0.5


def fork_frame_shape(half_width: float, length: float) -> tuple[int, int]:
    """(H, W) of ``draw_fork``'s picture of a road ``2 * half_width`` wide and ``length`` long."""
    return int((length + 2 * MARGIN) * PX), int((2 * half_width + 2 * MARGIN) * PX)


def fork_pixel(x: np.ndarray, y: np.ndarray, half_width: float, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Float pixel (column u, row v) of world point (x, y) in ``draw_fork``'s picture; integers are pixel centres."""
    return (x + half_width + MARGIN) * PX, (length + MARGIN - y) * PX


def draw_fork(state: np.ndarray, obstacle: np.ndarray, trail: list[tuple[float, float]],
              half_width: float, length: float, obstacle_r: float, car_r: float) -> np.ndarray:
    """Returns an (H, W, 3) uint8 top-down picture: road, goal line, obstacle, trail and car."""
    h, w = fork_frame_shape(half_width, length)
    img = np.empty((h, w, 3), np.uint8)
    img[:] = (70, 140, 70)  # grass
    cols = np.arange(w)
    xs = cols / PX - half_width - MARGIN
    img[:, np.abs(xs) <= half_width] = (90, 90, 95)  # road

    def to_px(x: float, y: float) -> tuple[int, int]:
        u, v = fork_pixel(x, y, half_width, length)
        return int(round(v)), int(round(u))

    gr, _ = to_px(0, length)
    img[max(gr - 2, 0):gr + 2, np.abs(xs) <= half_width] = (240, 240, 240)
    _disc(img, *to_px(*obstacle), obstacle_r * PX, (200, 50, 50))
    for x, y in trail:
        r, c = to_px(x, y)
        if 0 <= r < h and 0 <= c < w:
            img[max(r - 1, 0):r + 1, max(c - 1, 0):c + 1] = (250, 220, 90)
    _disc(img, *to_px(state[0], state[1]), car_r * PX, (60, 120, 230))
    hr, hc = to_px(state[0] + 0.3 * np.sin(state[2]), state[1] + 0.3 * np.cos(state[2]))
    _disc(img, hr, hc, 2, (255, 255, 255))
    return img


def _disc(img: np.ndarray, r: int, c: int, radius: float, color: tuple[int, int, int]) -> None:
    h, w, _ = img.shape
    rr, cc = np.ogrid[:h, :w]
    img[(rr - r) ** 2 + (cc - c) ** 2 <= radius**2] = color


SKIN, SLEEVE = (224, 172, 140), (60, 70, 120)


def draw_person_hand(frame: np.ndarray, u: float, v: float, scale: float = 1.0) -> np.ndarray:
    """A copy of ``frame`` (H, W, 3) uint8 with a person's arm and hand drawn in: a sleeve from the bottom
    edge up to pixel (``u``, ``v``), and a hand there (``scale`` 1 is sized for a 200-pixel-wide frame).

    What a camera sees during kinesthetic teaching: the demonstrator's own arm over the scene."""
    out = np.array(frame, copy=True)
    h, w, _ = out.shape
    s = scale * max(h, w) / 200.0
    rr, cc = np.ogrid[:h, :w]
    # the forearm: a thick segment from below the frame's bottom edge (right of the hand) to the hand
    u0, v0 = u + 0.35 * h, h + 0.1 * h
    du, dv = u - u0, v - v0
    t = np.clip(((cc - u0) * du + (rr - v0) * dv) / max(du * du + dv * dv, 1e-9), 0, 1)
    dist2 = (cc - (u0 + t * du)) ** 2 + (rr - (v0 + t * dv)) ** 2
    out[dist2 <= (9 * s) ** 2] = SLEEVE
    out[(rr - v) ** 2 + (cc - u) ** 2 <= (8 * s) ** 2] = SKIN
    return out

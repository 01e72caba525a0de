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


# ---- small anti-aliased pictures for pixel observations (drawn at their size every step) -----------------
# Pixel (row, col) covers [row, row + 1) x [col, col + 1) of the picture's pixel grid: float pixel
# coordinates whose integer values are pixel centres are ``u = col``, ``v = row``. Shapes are drawn with
# their coverage of each pixel (approximated by clip(half-width + 0.5 - distance, 0, 1)), so a car moving
# by a tenth of a pixel changes the picture.
GRASS, ROAD, GOAL_LINE = (70, 140, 70), (90, 90, 95), (240, 240, 240)
OBSTACLE, CAR, NOSE = (200, 50, 50), (60, 120, 230), (255, 255, 255)


def _coverage(dist: np.ndarray, half: float) -> np.ndarray:
    """Fraction of a pixel covered by a shape whose edge lies ``half - dist`` pixels beyond the pixel's centre."""
    return np.clip(half + 0.5 - dist, 0.0, 1.0)


def _blend(img: np.ndarray, alpha: np.ndarray, color: tuple[int, int, int]) -> None:
    """``img`` (h, w, 3) uint8 <- ``alpha`` (h, w) of ``color`` over it, rounded."""
    a = alpha[..., None].astype(np.float32)
    img[:] = (img * (1.0 - a) + np.asarray(color, np.float32) * a + 0.5).astype(np.uint8)


def blend_disc(img: np.ndarray, v: float, u: float, radius: float, color: tuple[int, int, int]) -> None:
    """Draws an anti-aliased disc of ``radius`` pixels centred at float pixel (``u``, ``v``) into ``img``, in place."""
    h, w, _ = img.shape
    r0, r1 = max(int(np.floor(v - radius - 1)), 0), min(int(np.ceil(v + radius + 1)) + 1, h)
    c0, c1 = max(int(np.floor(u - radius - 1)), 0), min(int(np.ceil(u + radius + 1)) + 1, w)
    if r0 >= r1 or c0 >= c1:
        return
    rr = np.arange(r0, r1, dtype=np.float32)[:, None] - v
    cc = np.arange(c0, c1, dtype=np.float32)[None, :] - u
    _blend(img[r0:r1, c0:c1], _coverage(np.sqrt(rr * rr + cc * cc), radius), color)


class ForkPainter:
    """Fork's whole road seen from above, ``height`` pixels tall, for pixel observations (no trail: the
    picture shows the present only). The view is fixed: the road, the goal line, the obstacle, the car
    (at least a pixel in radius) and a white dot ahead of it that shows its heading."""

    def __init__(self, height: int, half_width: float, length: float) -> None:
        self.half_width, self.length = float(half_width), float(length)
        self.scale = height / (length + 2 * MARGIN)  # pixels per world unit
        self.shape = (int(height), int(round((2 * half_width + 2 * MARGIN) * self.scale)))
        h, w = self.shape
        bg = np.empty((h, w, 3), np.uint8)
        bg[:] = GRASS
        u_mid, _ = self.pixel(0.0, 0.0)
        road = _coverage(np.abs(np.arange(w, dtype=np.float32) - u_mid), half_width * self.scale)
        _blend(bg, np.broadcast_to(road, (h, w)), ROAD)
        _, v_goal = self.pixel(0.0, length)
        line = _coverage(np.abs(np.arange(h, dtype=np.float32) - v_goal), max(0.5, 0.05 * self.scale))
        _blend(bg, line[:, None] * (road[None, :] > 0), GOAL_LINE)
        self.background = bg

    def pixel(self, x: float, y: float) -> tuple[float, float]:
        """Float pixel (u, v) of world point (x, y); y grows up the picture."""
        return (x + self.half_width + MARGIN) * self.scale - 0.5, (self.length + MARGIN - y) * self.scale - 0.5

    def paint(self, state: np.ndarray, obstacle: np.ndarray, obstacle_r: float, car_r: float) -> np.ndarray:
        """A fresh (H, W, 3) uint8 picture of the car at ``state`` (x, y, heading) and the obstacle at (x, y)."""
        img = self.background.copy()
        u, v = self.pixel(*obstacle)
        blend_disc(img, v, u, obstacle_r * self.scale, OBSTACLE)
        x, y, th = (float(s) for s in state[:3])
        u, v = self.pixel(x, y)
        blend_disc(img, v, u, max(car_r * self.scale, 1.0), CAR)
        u, v = self.pixel(x + 2.5 * car_r * np.sin(th), y + 2.5 * car_r * np.cos(th))
        blend_disc(img, v, u, 0.5, NOSE)
        return img


class TrackPainter:
    """Track's road seen from above by a camera that rides with the car, ``size`` x ``size`` pixels.

    Rows are steps along the road (one row a step, the road ahead up the picture, ``behind`` rows behind the
    car); columns are lateral offsets from the car, ``half_view`` world units to each side. The car sits at
    a fixed pixel, the lane (``lane`` to each side of the centre line) moves under it."""

    def __init__(self, size: int, lane: float, half_view: float = 3.0, behind: int | None = None) -> None:
        self.shape = (int(size), int(size))
        self.scale = size / (2 * half_view)  # pixels per lateral world unit
        self.lane = float(lane)
        self.behind = size // 8 if behind is None else int(behind)
        self.car_pixel = ((size - 1) / 2, size - 1 - self.behind)  # (u, v)
        self.steps = np.arange(size - 1 - self.behind, -self.behind - 1, -1)  # (H,) step offset of each row from now
        self._cols = np.arange(size, dtype=np.float32)

    def paint(self, offsets: np.ndarray, car_r: float) -> np.ndarray:
        """A fresh picture; ``offsets`` (H,) is the road centre minus the car's x at each row's step (``steps``)."""
        h, w = self.shape
        img = np.empty((h, w, 3), np.uint8)
        img[:] = GRASS
        u_centre = self.car_pixel[0] + np.asarray(offsets, np.float32)[:, None] * self.scale  # (H, 1)
        _blend(img, _coverage(np.abs(self._cols[None, :] - u_centre), self.lane * self.scale), ROAD)
        blend_disc(img, self.car_pixel[1], self.car_pixel[0], max(car_r * self.scale, 1.0), CAR)
        return img


SKIN, SLEEVE = (224, 172, 140), (60, 70, 120)
MASK = (0, 0, 0)
PERSON_MODES = ("none", "hand", "mask")
"""What a pixel observation shows of a kinesthetic demonstrator (``person=`` of fork and pusht): nothing, their
hand and arm over the agent they hold, or that hand-and-arm region masked out (whether a person is there or not)."""


def person_silhouette(shape: tuple[int, int], u: float, v: float, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Boolean (H, W) masks of a person's forearm and hand in a frame of ``shape`` (H, W): a sleeve from below
    the bottom edge up to pixel (``u``, ``v``), and a hand there (``scale`` 1 is sized for a 200-pixel frame).
    The silhouette depends only on the hand's pixel, so a policy's camera can mask it with or without a person."""
    h, w = shape
    s = scale * max(h, w) / 200.0
    rr, cc = np.ogrid[:h, :w]
    u0, v0 = u + 0.35 * h, h + 0.1 * h  # the elbow side: below the frame's bottom edge, right of the hand
    du, dv = u - u0, v - v0
    t = np.clip(((cc - u0) * du + (rr - v0) * dv) / max(du * du + dv * dv, 1e-9), 0, 1)
    arm = (cc - (u0 + t * du)) ** 2 + (rr - (v0 + t * dv)) ** 2 <= (9 * s) ** 2
    hand = (rr - v) ** 2 + (cc - u) ** 2 <= (8 * s) ** 2
    return arm, hand


def draw_person_hand(frame: np.ndarray, u: float, v: float, scale: float = 1.0) -> np.ndarray:
    """A copy of ``frame`` (H, W, 3) uint8 with a person's arm and hand (``person_silhouette``) drawn in.

    What a camera sees during kinesthetic teaching: the demonstrator's own arm over the scene."""
    out = np.array(frame, copy=True)
    arm, hand = person_silhouette(out.shape[:2], u, v, scale)
    out[arm] = SLEEVE
    out[hand] = SKIN
    return out


def person_view(frame: np.ndarray, u: float, v: float, person: str, scale: float = 1.0) -> np.ndarray:
    """``frame`` as the camera records it under ``person`` (``PERSON_MODES``) with the hand at pixel (u, v):
    unchanged (``none``), the hand and arm drawn in (``hand``), or their silhouette painted ``MASK`` (``mask``)."""
    if person == "none":
        return frame
    if person == "hand":
        return draw_person_hand(frame, u, v, scale)
    out = np.array(frame, copy=True)
    arm, hand = person_silhouette(out.shape[:2], u, v, scale)
    out[arm | hand] = MASK
    return out

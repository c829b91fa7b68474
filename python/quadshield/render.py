"""`render_mode="rgb_array"`: a pure-NumPy picture of the vehicles, the reference and the obstacles.

Two panels side by side: top view (x right, y up) and side view (x right, z up), each covering the
arena's half width around the reference centre. Obstacles are grey discs (their projections), the
reference circle is blue, past positions of the first vehicle a thin green trail, vehicles red dots
with their thrust axis as a short dark segment.
"""

from __future__ import annotations

import numpy as np

WIDTH, HEIGHT = 640, 320  # the image: (HEIGHT, WIDTH, 3) uint8

_BG = np.array([250, 250, 250], np.uint8)
_GRID = np.array([225, 225, 225], np.uint8)
_REF = np.array([40, 90, 220], np.uint8)
_OBST = np.array([150, 150, 150], np.uint8)
_VEH = np.array([220, 30, 30], np.uint8)
_AXIS = np.array([30, 30, 30], np.uint8)
_TRAIL = np.array([40, 160, 60], np.uint8)


def _rotation_e3(q: np.ndarray) -> np.ndarray:
    s, a, b, c = q
    return np.array([2 * (a * c + s * b), 2 * (b * c - s * a), s * s - a * a - b * b + c * c])


class Canvas:
    """Maps world coordinates of one panel to pixels."""

    def __init__(self, img: np.ndarray, x0: int, center: tuple[float, float], half: float):
        self.img, self.x0 = img, x0
        self.size = img.shape[0]
        self.center, self.scale = center, self.size / (2 * half)

    def px(self, u: np.ndarray | float, v: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        col = self.x0 + (np.asarray(u) - self.center[0]) * self.scale + self.size / 2
        row = self.size / 2 - (np.asarray(v) - self.center[1]) * self.scale
        return row.astype(int), col.astype(int)

    def dots(self, u, v, color, radius: int = 1) -> None:
        rows, cols = self.px(u, v)
        for dr in range(-radius, radius + 1):
            for dc in range(-radius, radius + 1):
                if dr * dr + dc * dc > radius * radius:
                    continue
                r, c = rows + dr, cols + dc
                ok = (r >= 0) & (r < self.size) & (c >= self.x0) & (c < self.x0 + self.size)
                self.img[r[ok], c[ok]] = color

    def disc(self, u: float, v: float, radius: float, color) -> None:
        rr, cc = np.mgrid[0 : self.size, self.x0 : self.x0 + self.size]
        pu = (cc - self.x0 - self.size / 2) / self.scale + self.center[0]
        pv = (self.size / 2 - rr) / self.scale + self.center[1]
        inside = (pu - u) ** 2 + (pv - v) ** 2 <= radius**2
        self.img[rr[inside], cc[inside]] = color

    def segment(self, a: np.ndarray, b: np.ndarray, color) -> None:
        t = np.linspace(0.0, 1.0, 12)
        self.dots(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), color, radius=0)


def draw(
    states: np.ndarray,
    obstacles: list[tuple[tuple[float, float, float], float]],
    reference: np.ndarray,
    trail: np.ndarray | None = None,
    view_half_width: float = 2.0,
    reference_center: tuple[float, float, float] = (0.0, 0.0, 2.0),
) -> np.ndarray:
    """The picture for vehicles `states` (N, 13), `reference` points (M, 3), `trail` (K, 3)."""
    img = np.empty((HEIGHT, WIDTH, 3), np.uint8)
    img[:] = _BG
    cx, cy, cz = reference_center
    top = Canvas(img, 0, (cx, cy), view_half_width)
    side = Canvas(img, HEIGHT, (cx, cz), view_half_width)
    img[:, HEIGHT - 1 : HEIGHT + 1] = _GRID
    for panel in (top, side):
        ticks = np.arange(-np.floor(view_half_width), np.floor(view_half_width) + 1)
        for t in ticks:
            _, c = panel.px(panel.center[0] + t, 0.0)
            if panel.x0 <= c < panel.x0 + panel.size:
                img[:, c] = _GRID
            r, _ = panel.px(0.0, panel.center[1] + t)
            if 0 <= r < panel.size:
                img[r, panel.x0 : panel.x0 + panel.size] = _GRID
    for (ox, oy, oz), rad in obstacles:
        top.disc(ox, oy, rad, _OBST)
        side.disc(ox, oz, rad, _OBST)
    top.dots(reference[:, 0], reference[:, 1], _REF)
    side.dots(reference[:, 0], reference[:, 2], _REF)
    if trail is not None and len(trail):
        top.dots(trail[:, 0], trail[:, 1], _TRAIL, radius=0)
        side.dots(trail[:, 0], trail[:, 2], _TRAIL, radius=0)
    for x in states:
        if not np.isfinite(x).all():
            continue
        r = x[:3]
        tip = r + 0.25 * _rotation_e3(x[3:7])
        top.segment(r[[0, 1]], tip[[0, 1]], _AXIS)
        side.segment(r[[0, 2]], tip[[0, 2]], _AXIS)
        top.dots([r[0]], [r[1]], _VEH, radius=3)
        side.dots([r[0]], [r[2]], _VEH, radius=3)
    return img

"""Plane geometry of the simulator: wall sets, a grid that culls them, rays, distances, footprints.

Walls are line segments `(x1, y1, x2, y2)` in metres. Every function here is vectorised over all
rays and all walls at once; the per-tick cost is kept low by asking a :class:`WallGrid` only for
the walls that can matter at the robot's position (cached per grid cell).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
B = npt.NDArray[np.bool_]

__all__ = [
    "Rect",
    "WallGrid",
    "WallSet",
    "cast_rays",
    "cast_rays_circles",
    "rect_clearance",
    "rect_hits_circles",
    "rect_hits_walls",
    "segment_distances",
]


@dataclass(frozen=True, eq=False)
class WallSet:
    """Walls as contiguous arrays: start point, direction (end - start) and length, metres."""

    x1: F64
    y1: F64
    ex: F64
    ey: F64
    length: F64
    index: npt.NDArray[np.int64]
    """Row of each wall in the map's wall array."""

    @classmethod
    def from_segments(cls, walls: F64, index: npt.NDArray[np.int64] | None = None) -> WallSet:
        """A wall set from an (W, 4) array; zero-length walls are left out (they echo nothing)."""
        w = np.asarray(walls, dtype=np.float64).reshape(-1, 4)
        idx = np.arange(len(w), dtype=np.int64) if index is None else np.asarray(index, np.int64)
        ex = w[:, 2] - w[:, 0]
        ey = w[:, 3] - w[:, 1]
        length = np.hypot(ex, ey)
        keep = length > 0.0
        return cls(
            x1=np.ascontiguousarray(w[keep, 0]),
            y1=np.ascontiguousarray(w[keep, 1]),
            ex=np.ascontiguousarray(ex[keep]),
            ey=np.ascontiguousarray(ey[keep]),
            length=np.ascontiguousarray(length[keep]),
            index=np.ascontiguousarray(idx[keep]),
        )

    def __len__(self) -> int:
        return int(self.x1.shape[0])

    def subset(self, rows: npt.NDArray[np.int64]) -> WallSet:
        return WallSet(
            self.x1[rows],
            self.y1[rows],
            self.ex[rows],
            self.ey[rows],
            self.length[rows],
            self.index[rows],
        )


def segment_distances(px: float, py: float, walls: WallSet) -> tuple[F64, F64, F64]:
    """Distance from the point to each wall, and each wall's closest point (x, y)."""
    qx = px - walls.x1
    qy = py - walls.y1
    u = np.clip((qx * walls.ex + qy * walls.ey) / (walls.length * walls.length), 0.0, 1.0)
    cx = walls.x1 + u * walls.ex
    cy = walls.y1 + u * walls.ey
    return np.hypot(px - cx, py - cy), cx, cy


@dataclass
class WallGrid:
    """Walls bucketed by square grid cell: each cell keeps those within `reach` of any point in it.

    Buckets are computed the first time a cell is asked for and cached, so a big map costs only
    the cells the robot drives through.
    """

    walls: WallSet
    cell: float
    reach: float
    _cache: dict[tuple[int, int], WallSet] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        self._radius = self.reach + self.cell * math.sqrt(0.5)

    def near(self, x: float, y: float) -> WallSet:
        """Every wall within `reach` of the point (and some a little farther)."""
        key = (math.floor(x / self.cell), math.floor(y / self.cell))
        found = self._cache.get(key)
        if found is None:
            cx = (key[0] + 0.5) * self.cell
            cy = (key[1] + 0.5) * self.cell
            d, _, _ = segment_distances(cx, cy, self.walls)
            found = self.walls.subset(np.flatnonzero(d <= self._radius).astype(np.int64))
            self._cache[key] = found
        return found


def cast_rays(ox: F64, oy: F64, dx: F64, dy: F64, walls: WallSet, *, cos_limit: float = 0.0) -> F64:
    """Distance along each ray to the first wall it hits, `inf` where none.

    `ox, oy` broadcast against `dx, dy` (e.g. origins (n, 1) and unit directions (n, k)); the
    result has their broadcast shape. A hit whose incidence (the angle between the ray and the
    wall's normal) has a cosine below `cos_limit` is a specular miss and does not count.
    """
    o_x = np.asarray(ox, dtype=np.float64)[..., None]
    o_y = np.asarray(oy, dtype=np.float64)[..., None]
    d_x = np.asarray(dx, dtype=np.float64)[..., None]
    d_y = np.asarray(dy, dtype=np.float64)[..., None]
    qx = walls.x1 - o_x
    qy = walls.y1 - o_y
    den = d_x * walls.ey - d_y * walls.ex
    tnum = qx * walls.ey - qy * walls.ex
    unum = qx * d_y - qy * d_x
    # Signs instead of divisions: den == 0 (parallel) never passes `absden >= limit > 0`.
    sgn = np.where(den < 0.0, -1.0, 1.0)
    absden = den * sgn
    un = unum * sgn
    ok = absden >= np.maximum(cos_limit * walls.length, 1e-12)
    ok &= un >= 0.0
    ok &= un <= absden
    ok &= tnum * sgn > 0.0
    t = np.divide(tnum, den, out=np.full(ok.shape, np.inf), where=ok)
    return np.asarray(t.min(axis=-1, initial=np.inf), dtype=np.float64)


def cast_rays_circles(ox: F64, oy: F64, dx: F64, dy: F64, circles: F64, radius: float) -> F64:
    """Distance along each unit ray to the first circle `(K, 2)` of `radius` it enters; `inf`."""
    if circles.shape[0] == 0:
        return np.full(np.broadcast_shapes(np.shape(ox), np.shape(dx)), np.inf)
    fx = np.asarray(ox, dtype=np.float64)[..., None] - circles[:, 0]
    fy = np.asarray(oy, dtype=np.float64)[..., None] - circles[:, 1]
    d_x = np.asarray(dx, dtype=np.float64)[..., None]
    d_y = np.asarray(dy, dtype=np.float64)[..., None]
    b = fx * d_x + fy * d_y
    c = fx * fx + fy * fy - radius * radius
    disc = b * b - c
    ok = disc >= 0.0
    root = np.sqrt(np.where(ok, disc, 0.0))
    t = -b - root
    t = np.where(t > 0.0, t, -b + root)  # origin inside a circle: its far side
    t = np.where(ok & (t > 0.0), t, np.inf)
    return np.asarray(t.min(axis=-1), dtype=np.float64)


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle in the robot frame (x forward, y left), metres."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    @property
    def circumradius(self) -> float:
        """Largest distance from the robot centre to a corner."""
        return max(
            math.hypot(x, y) for x in (self.x_min, self.x_max) for y in (self.y_min, self.y_max)
        )

    def corners(self) -> F64:
        """The four corners, counter-clockwise from rear right, shape (4, 2)."""
        return np.array(
            [
                [self.x_min, self.y_min],
                [self.x_max, self.y_min],
                [self.x_max, self.y_max],
                [self.x_min, self.y_max],
            ]
        )


def _to_robot(x: float, y: float, theta: float, px: F64, py: F64) -> tuple[F64, F64]:
    c, s = math.cos(theta), math.sin(theta)
    dx = px - x
    dy = py - y
    return c * dx + s * dy, c * dy - s * dx


def rect_hits_walls(x: float, y: float, theta: float, rect: Rect, walls: WallSet) -> B:
    """Per wall: does it cross or lie inside the rectangle placed at pose (x, y, theta)?

    Liang-Barsky clipping of each wall against the rectangle in the robot frame.
    """
    if len(walls) == 0:
        return np.zeros(0, dtype=bool)
    c, s = math.cos(theta), math.sin(theta)
    ax, ay = _to_robot(x, y, theta, walls.x1, walls.y1)
    ex = c * walls.ex + s * walls.ey
    ey = c * walls.ey - s * walls.ex
    p = np.stack([-ex, ex, -ey, ey])
    q = np.stack([ax - rect.x_min, rect.x_max - ax, ay - rect.y_min, rect.y_max - ay])
    parallel = p == 0.0
    outside = (parallel & (q < 0.0)).any(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
    t0 = np.where(p < 0.0, r, 0.0).max(axis=0, initial=0.0)
    t1 = np.where(p > 0.0, r, 1.0).min(axis=0, initial=1.0)
    return np.asarray(~outside & (t0 <= t1), dtype=bool)


def rect_clearance(x: float, y: float, theta: float, rect: Rect, walls: WallSet) -> float:
    """Smallest distance between the rectangle at pose (x, y, theta) and any wall (0 if one
    touches it, `inf` with no walls)."""
    if len(walls) == 0:
        return math.inf
    if rect_hits_walls(x, y, theta, rect, walls).any():
        return 0.0
    c, s = math.cos(theta), math.sin(theta)
    best = math.inf
    for cx, cy in rect.corners():
        d, _, _ = segment_distances(x + c * cx - s * cy, y + s * cx + c * cy, walls)
        best = min(best, float(d.min()))
    for px, py in ((walls.x1, walls.y1), (walls.x1 + walls.ex, walls.y1 + walls.ey)):
        ax, ay = _to_robot(x, y, theta, px, py)
        dx = np.maximum(np.maximum(rect.x_min - ax, ax - rect.x_max), 0.0)
        dy = np.maximum(np.maximum(rect.y_min - ay, ay - rect.y_max), 0.0)
        best = min(best, float(np.hypot(dx, dy).min()))
    return best


def rect_hits_circles(
    x: float, y: float, theta: float, rect: Rect, circles: F64, radius: float
) -> B:
    """Per circle: does it overlap the rectangle placed at pose (x, y, theta)?"""
    if circles.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    cx, cy = _to_robot(x, y, theta, circles[:, 0], circles[:, 1])
    nx = np.clip(cx, rect.x_min, rect.x_max)
    ny = np.clip(cy, rect.y_min, rect.y_max)
    return np.asarray((cx - nx) ** 2 + (cy - ny) ** 2 <= radius * radius, dtype=bool)

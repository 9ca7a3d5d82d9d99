"""A closed route (the loop the expert drives) parameterised by arc length.

Projection searches a short window of segments around the last one, so a route that passes a
place twice (the two lanes of a dead end) is followed in order; a global search finds the
start. Plain Python floats: at a handful of segments per tick they beat numpy's call overhead.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from studkit.sim.errors import MapError
from studkit.sim.geometry import F64

__all__ = ["Projection", "Route"]


@dataclass(frozen=True)
class Projection:
    """Where a point lies relative to the route."""

    s: float
    """Arc length of the closest route point, metres from the first point."""
    index: int
    """Segment holding it."""
    lateral: float
    """Signed distance from the route, positive to its left."""
    heading: float
    """Direction of the route there, radians."""


class Route:
    """A closed polyline: after the last point comes the first."""

    def __init__(self, points: F64, *, name: str = "route") -> None:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if pts.shape[0] < 2:
            raise MapError(f"{name}: a route needs at least 2 points, found {pts.shape[0]}")
        nxt = np.roll(pts, -1, axis=0)
        d = nxt - pts
        length = np.hypot(d[:, 0], d[:, 1])
        keep = length > 1e-9
        pts, d, length = pts[keep], d[keep], length[keep]
        self.points = pts
        self._x = pts[:, 0].tolist()
        self._y = pts[:, 1].tolist()
        self._ux = (d[:, 0] / length).tolist()
        self._uy = (d[:, 1] / length).tolist()
        self._len = length.tolist()
        s0 = np.concatenate([[0.0], np.cumsum(length)[:-1]])
        self._s0 = s0.tolist()
        self._arrays = (s0, pts[:, 0].copy(), pts[:, 1].copy(), d[:, 0] / length, d[:, 1] / length)
        self.length = float(length.sum())
        self.n = len(self._x)

    def _on(self, i: int, x: float, y: float) -> tuple[float, float, float]:
        """(squared distance, position along, signed lateral) of the point on segment i."""
        dx, dy = x - self._x[i], y - self._y[i]
        ux, uy = self._ux[i], self._uy[i]
        a = dx * ux + dy * uy
        a = 0.0 if a < 0.0 else min(a, self._len[i])
        px, py = dx - a * ux, dy - a * uy
        return px * px + py * py, a, ux * dy - uy * dx

    def project(
        self, x: float, y: float, hint: int | None = None, *, back: int = 2, ahead: int = 8
    ) -> Projection:
        """The closest route point, searched from `hint - back` to `hint + ahead` (or all)."""
        if hint is None:
            candidates: range | list[int] = range(self.n)
        else:
            candidates = [(hint + k) % self.n for k in range(-back, ahead + 1)]
        best = (math.inf, 0.0, 0.0)
        bi = 0
        for i in candidates:
            r = self._on(i, x, y)
            if r[0] < best[0]:
                best, bi = r, i
        _, a, lat = best
        s = self._s0[bi] + a
        return Projection(s, bi, lat, math.atan2(self._uy[bi], self._ux[bi]))

    def wrap(self, s: float) -> float:
        return s % self.length

    def segment_at(self, s: float) -> int:
        return max(0, bisect.bisect_right(self._s0, self.wrap(s)) - 1)

    def point_at(self, s: float) -> tuple[float, float, float]:
        """(x, y, heading) of the route at arc length `s` (wrapping round the loop)."""
        s = self.wrap(s)
        i = self.segment_at(s)
        a = s - self._s0[i]
        ux, uy = self._ux[i], self._uy[i]
        return self._x[i] + a * ux, self._y[i] + a * uy, math.atan2(uy, ux)

    def points_at(self, s: F64) -> tuple[F64, F64, F64]:
        """:meth:`point_at` for an array of arc lengths: (x, y, heading) arrays."""
        s0, x, y, ux, uy = self._arrays
        sw = np.mod(s, self.length)
        i = np.clip(np.searchsorted(s0, sw, side="right") - 1, 0, self.n - 1)
        a = sw - s0[i]
        return x[i] + a * ux[i], y[i] + a * uy[i], np.arctan2(uy[i], ux[i])

    def turn_between(self, s0: float, s1: float) -> float:
        """Largest heading change (radians, absolute) from `s0` to any point up to `s1`."""
        h0 = self.point_at(s0)[2]
        i0, i1 = self.segment_at(s0), self.segment_at(s1)
        worst = 0.0
        i = i0
        for _ in range(self.n):
            dh = math.atan2(self._uy[i], self._ux[i]) - h0
            worst = max(worst, abs(math.atan2(math.sin(dh), math.cos(dh))))
            if i == i1:
                break
            i = (i + 1) % self.n
        return worst

"""Moving obstacles: pedestrians walking the route, each in a lane to one side of it.

A pedestrian is a circle (radius 0.25 m) at an arc length along the route plus a lateral lane
offset. Most walk towards the robot (against the route) at 0.5 to 1.0 m/s keeping to their
right; some walk the robot's way slower than it, keeping to theirs. They do not dodge: the
expert passes them on the other side of the route and slows down near them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from studkit.sim.geometry import F64
from studkit.sim.route import Route

__all__ = ["PEDESTRIAN_RADIUS", "Crowd"]

PEDESTRIAN_RADIUS = 0.25
LANE = 0.45
KEEP_AWAY_FROM_START = 6.0


@dataclass
class Crowd:
    """K pedestrians on a route; `xy` is their (K, 2) positions after each `step`."""

    route: Route
    s: F64
    speed: F64
    """Signed: negative walks against the route (towards a robot driving it)."""
    lane: F64
    radius: float = PEDESTRIAN_RADIUS

    @classmethod
    def spawn(cls, route: Route, count: int, rng: np.random.Generator, *, start_s: float) -> Crowd:
        """`count` pedestrians spread along the route, none near arc length `start_s`."""
        span = max(route.length - 2 * KEEP_AWAY_FROM_START, 1.0)
        s = start_s + KEEP_AWAY_FROM_START + rng.random(count) * span
        oncoming = rng.random(count) < 0.7
        speed = np.where(oncoming, -rng.uniform(0.5, 1.0, count), rng.uniform(0.15, 0.3, count))
        # Keep right: against the route that is the route's left, along it the route's right.
        lane = np.where(oncoming, LANE, -LANE)
        return cls(route, s % route.length, speed, lane)

    def __post_init__(self) -> None:
        self.xy: F64 = self._positions()

    def __len__(self) -> int:
        return int(self.s.shape[0])

    def _positions(self) -> F64:
        x, y, h = self.route.points_at(self.s)
        return np.stack([x - np.sin(h) * self.lane, y + np.cos(h) * self.lane], axis=1)

    def near(self, x: float, y: float, radius: float) -> F64:
        """Positions of the pedestrians whose centre is within `radius` of the point."""
        d2 = (self.xy[:, 0] - x) ** 2 + (self.xy[:, 1] - y) ** 2
        return self.xy[d2 <= radius * radius]

    def step(self, dt: float) -> None:
        """Walk on for dt seconds (pedestrians keep their lane; the robot must pass them)."""
        self.s = (self.s + self.speed * dt) % self.route.length
        self.xy = self._positions()

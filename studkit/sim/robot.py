"""The Pioneer 3-DX body: a differential drive with a rectangular footprint.

Footprint from ARIA's p3dx.p: 455 mm long (210 mm ahead of the wheel axle, 245 mm behind it) and
381 mm wide, centred on the axle midpoint, the frame the sonar poses are given in. Commands are
held for one tick and integrated exactly along the arc they describe.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from studkit.sim.geometry import Rect

__all__ = ["P3DX", "RobotModel", "step", "wrap_angle"]


@dataclass(frozen=True)
class RobotModel:
    """Body and limits of a differential-drive robot."""

    name: str
    length_front: float
    length_rear: float
    width: float
    max_linear: float
    max_angular: float

    @property
    def footprint(self) -> Rect:
        h = self.width / 2
        return Rect(-self.length_rear, self.length_front, -h, h)


P3DX = RobotModel(
    name="p3dx",
    length_front=0.210,
    length_rear=0.245,
    width=0.381,
    max_linear=1.2,
    max_angular=math.radians(300.0),
)


def wrap_angle(a: float) -> float:
    """The angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def step(
    x: float, y: float, theta: float, v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """The pose after driving (v, w) for dt seconds: a straight line or a circular arc."""
    if abs(w) < 1e-9:
        return x + v * dt * math.cos(theta), y + v * dt * math.sin(theta), theta
    th = theta + w * dt
    r = v / w
    return (
        x + r * (math.sin(th) - math.sin(theta)),
        y - r * (math.cos(th) - math.cos(theta)),
        wrap_angle(th),
    )

"""The sonar model: each transducer a cone of rays, the nearest echo, specular misses, noise.

A transducer of the profile sits at its mounting pose; its cone (`cone_deg` wide) is sampled by
`rays` rays. A ray echoes from the first wall it hits unless its incidence (the angle between the
ray and the wall's normal) is above `specular_deg`, a specular miss: smooth walls reflect such a
ray away. The reading is the nearest echo among the cone's rays, clamped to the transducer's
`[range_min, range_max]`; with no echo within range it is `range_max`. Pedestrians (circles) echo
from any angle. Gaussian noise (`noise_std`) is added to echoes, never to max-range readings.

Like the robot's driver (ARIA's ArSensorReading), the simulator places the echo on the
transducer's axis: the point is `mount + r * axis` in the robot frame, and the distance the
dataset keeps is its norm, measured from the robot centre (paper Eq. 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from studkit.errors import UsageError
from studkit.profiles import Profile
from studkit.sim.geometry import F64, WallSet, cast_rays, cast_rays_circles

__all__ = ["SonarArray", "SonarModel"]


@dataclass(frozen=True)
class SonarModel:
    """Parameters of the transducer model (the profile gives poses and ranges)."""

    cone_deg: float = 25.0
    rays: int = 7
    specular_deg: float = 65.0
    noise_std: float = 0.01

    def __post_init__(self) -> None:
        if self.rays < 1:
            msg = f"sonar rays per cone must be at least 1, got {self.rays}"
            raise UsageError(msg)
        if not 0.0 <= self.cone_deg < 180.0:
            msg = f"sonar cone must be in [0, 180) degrees, got {self.cone_deg}"
            raise UsageError(msg)
        if not 0.0 < self.specular_deg <= 90.0:
            msg = f"specular limit must be in (0, 90] degrees, got {self.specular_deg}"
            raise UsageError(msg)
        if not (self.noise_std >= 0.0 and math.isfinite(self.noise_std)):
            msg = f"sonar noise must be a finite standard deviation >= 0, got {self.noise_std}"
            raise UsageError(msg)

    def ray_offsets(self) -> F64:
        """Angle of each ray from the transducer's axis, radians, spread evenly over the cone."""
        half = math.radians(self.cone_deg) / 2.0
        if self.rays == 1:
            return np.zeros(1)
        return np.linspace(-half, half, self.rays)

    def to_dict(self) -> dict[str, float | int]:
        return {
            "cone_deg": self.cone_deg,
            "rays": self.rays,
            "specular_deg": self.specular_deg,
            "noise_std": self.noise_std,
        }


@dataclass(frozen=True, eq=False)
class SonarArray:
    """A profile's transducers with the ray directions of the model, precomputed in robot frame."""

    model: SonarModel
    mount_x: F64
    mount_y: F64
    axis_x: F64
    axis_y: F64
    ray_x: F64
    """(n, rays) unit directions in the robot frame."""
    ray_y: F64
    range_min: F64
    range_max: F64
    cos_limit: float
    _rays_aug: F64
    """(n, rays, 3): each ray's direction (dx, dy) and `mount x dir`, for the batched product."""

    @classmethod
    def from_profile(cls, profile: Profile, model: SonarModel | None = None) -> SonarArray:
        m = model or SonarModel()
        heads = np.radians([s.heading_deg for s in profile.sensors])
        angles = heads[:, None] + m.ray_offsets()[None, :]
        mx = np.array([s.x for s in profile.sensors], dtype=np.float64)
        my = np.array([s.y for s in profile.sensors], dtype=np.float64)
        rx, ry = np.cos(angles), np.sin(angles)
        aug = np.stack([rx, ry, mx[:, None] * ry - my[:, None] * rx], axis=-1)
        return cls(
            model=m,
            mount_x=mx,
            mount_y=my,
            axis_x=np.cos(heads),
            axis_y=np.sin(heads),
            ray_x=rx,
            ray_y=ry,
            range_min=np.array([s.range_min for s in profile.sensors], dtype=np.float64),
            range_max=np.array([s.range_max for s in profile.sensors], dtype=np.float64),
            cos_limit=math.cos(math.radians(m.specular_deg)),
            _rays_aug=np.ascontiguousarray(aug),
        )

    @property
    def n(self) -> int:
        return int(self.mount_x.shape[0])

    @property
    def rays_per_tick(self) -> int:
        return int(self.ray_x.size)

    @property
    def reach(self) -> float:
        """Farthest a ray can see from the robot centre: mount offset plus range."""
        return float(np.max(np.hypot(self.mount_x, self.mount_y) + self.range_max))

    def echoes(
        self,
        x: float,
        y: float,
        theta: float,
        walls: WallSet,
        pedestrians: F64 | None = None,
        pedestrian_radius: float = 0.0,
    ) -> F64:
        """Noise-free distance of each transducer's nearest echo from its mount, `inf` if none.

        Equal to :func:`studkit.sim.geometry.cast_rays` over the cone's rays (a test checks it),
        computed in the robot frame, where the rays are constant, with one batched matrix product
        over every (transducer, ray, wall): per transducer and wall the product yields `1 / t`
        and `u / t` (`t` along the ray, `u` along the wall), so the hit tests need no division.
        """
        n = self.n
        t = np.full(n, np.inf)
        nw = len(walls)
        if nw:
            c, s = math.cos(theta), math.sin(theta)
            wx = walls.x1 - x
            wy = walls.y1 - y
            px = c * wx + s * wy
            py = c * wy - s * wx
            ex = c * walls.ex + s * walls.ey
            ey = c * walls.ey - s * walls.ex
            tnum = (px - self.mount_x[:, None]) * ey - (py - self.mount_y[:, None]) * ex
            nonzero = tnum != 0.0
            inv = nonzero / np.where(nonzero, tnum, 1.0)  # 1 / tnum, 0 where the mount is on it
            base = np.empty((3, 2 * nw))
            base[0, :nw] = ey
            base[1, :nw] = -ex
            base[2, :nw] = 0.0
            base[0, nw:] = -py
            base[1, nw:] = px
            base[2, nw:] = -1.0
            prod = np.matmul(self._rays_aug, base * np.concatenate([inv, inv], axis=1)[:, None, :])
            key = prod[..., :nw]  # 1 / t  (den / tnum)
            un = prod[..., nw:]  # u / t  (unum / tnum)
            thr = np.abs(inv) * (self.cos_limit * walls.length)
            np.maximum(thr, 1e-300, out=thr)
            ok = un >= 0.0
            ok &= un <= key
            ok &= key >= thr[:, None, :]
            best = np.where(ok, key, 0.0).reshape(n, -1).max(axis=1)
            np.divide(1.0, best, out=t, where=best > 0.0)
        if pedestrians is not None and pedestrians.shape[0]:
            c, s = math.cos(theta), math.sin(theta)
            ox = (x + c * self.mount_x - s * self.mount_y)[:, None]
            oy = (y + s * self.mount_x + c * self.mount_y)[:, None]
            dx = c * self.ray_x - s * self.ray_y
            dy = s * self.ray_x + c * self.ray_y
            hit = cast_rays_circles(ox, oy, dx, dy, pedestrians, pedestrian_radius)
            t = np.minimum(t, hit.min(axis=1))
        return t

    def echoes_reference(self, x: float, y: float, theta: float, walls: WallSet) -> F64:
        """The same as :meth:`echoes` without pedestrians, through the generic ray caster."""
        c, s = math.cos(theta), math.sin(theta)
        ox = (x + c * self.mount_x - s * self.mount_y)[:, None]
        oy = (y + s * self.mount_x + c * self.mount_y)[:, None]
        dx = c * self.ray_x - s * self.ray_y
        dy = s * self.ray_x + c * self.ray_y
        t = cast_rays(ox, oy, dx, dy, walls, cos_limit=self.cos_limit)
        return np.asarray(t.min(axis=1), dtype=np.float64)

    def readings(self, echo: F64, noise: F64 | None = None) -> F64:
        """Transducer ranges from echo distances: noise on echoes, clamped, `range_max` if none."""
        hit = echo <= self.range_max
        r = echo if noise is None else echo + noise
        r = np.clip(r, self.range_min, self.range_max)
        return np.where(hit, r, self.range_max)

    def points(self, r: npt.ArrayLike) -> F64:
        """(..., n, 2) echo points in the robot frame: `mount + r * axis` for ranges `r`."""
        rr = np.asarray(r, dtype=np.float64)
        px = self.mount_x + rr * self.axis_x
        py = self.mount_y + rr * self.axis_y
        return np.stack([px, py], axis=-1)

    def centre_distances(self, r: npt.ArrayLike) -> F64:
        """Distance of each echo point from the robot centre (paper Eq. 1)."""
        rr = np.asarray(r, dtype=np.float64)
        return np.asarray(
            np.hypot(self.mount_x + rr * self.axis_x, self.mount_y + rr * self.axis_y),
            dtype=np.float64,
        )

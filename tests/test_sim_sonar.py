"""The sonar model and the geometry under it, against cases computed by hand in each test."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studkit.profiles import Profile
from studkit.sim.geometry import (
    WallGrid,
    WallSet,
    cast_rays,
    rect_clearance,
    rect_hits_circles,
    rect_hits_walls,
)
from studkit.sim.robot import P3DX, step
from studkit.sim.sonar import SonarArray, SonarModel

NO_NOISE = SonarModel(noise_std=0.0)


def one_sensor(x: float, y: float, heading_deg: float) -> Profile:
    """A profile with a single transducer (0.15 to 5 m) at the given mount."""
    data = {
        "name": "one",
        "rate_hz": 10.0,
        "units": {"distance": "m", "time": "s", "linear": "m/s", "angular": "rad/s"},
        "topics": {
            "sonar": "/s",
            "sonar_type": "sensor_msgs/msg/PointCloud",
            "cmd": "/c",
            "cmd_type": "geometry_msgs/msg/Twist",
        },
        "labels": {"kind": "continuous"},
        "sensors": [
            {
                "name": "s0",
                "x": x,
                "y": y,
                "heading_deg": heading_deg,
                "range_min": 0.15,
                "range_max": 5.0,
            }
        ],
    }
    return Profile.from_dict(data)


def walls(*segments: tuple[float, float, float, float]) -> WallSet:
    return WallSet.from_segments(np.array(segments, dtype=np.float64))


def ray_angles_deg(heading: float, cone: float = 25.0, rays: int = 7) -> list[float]:
    return [heading - cone / 2 + cone * k / (rays - 1) for k in range(rays)]


def reading(
    profile: Profile, pose: tuple[float, float, float], ws: WallSet, *, specular_deg: float = 65.0
) -> float:
    """The noise-free transducer reading of a one-sensor profile."""
    sonar = SonarArray.from_profile(profile, SonarModel(noise_std=0.0, specular_deg=specular_deg))
    echo = sonar.echoes(*pose, ws)
    return float(sonar.readings(echo)[0])


def test_facing_a_wall_head_on() -> None:
    # Mount 0.1 m ahead of the centre, facing +x; wall at x = 2: the axis ray travels 1.9 m.
    prof = one_sensor(0.1, 0.0, 0.0)
    ws = walls((2.0, -5.0, 2.0, 5.0))
    r = reading(prof, (0.0, 0.0, 0.0), ws)
    assert r == pytest.approx(1.9, abs=1e-12)
    sonar = SonarArray.from_profile(prof, NO_NOISE)
    assert sonar.centre_distances(np.array([r]))[0] == pytest.approx(2.0, abs=1e-12)
    assert sonar.points(np.array([r]))[0].tolist() == pytest.approx([2.0, 0.0], abs=1e-12)


def test_facing_a_wall_at_an_angle() -> None:
    # The robot turned 30 degrees: the ray of the cone closest to the wall's normal is the
    # lowest one, at 30 - 12.5 = 17.5 degrees; it starts at the mount, 0.1 m along 30 degrees.
    prof = one_sensor(0.1, 0.0, 0.0)
    ws = walls((2.0, -5.0, 2.0, 5.0))
    ox = 0.1 * math.cos(math.radians(30.0))
    expected = (2.0 - ox) / math.cos(math.radians(17.5))
    r = reading(prof, (0.0, 0.0, math.radians(30.0)), ws)
    assert r == pytest.approx(expected, abs=1e-12)
    # The point is reported on the transducer's axis: the centre distance is 0.1 + r.
    sonar = SonarArray.from_profile(prof, NO_NOISE)
    assert sonar.centre_distances(np.array([r]))[0] == pytest.approx(0.1 + expected, abs=1e-12)


def test_a_corner() -> None:
    # Facing 45 degrees into the corner of walls x = 2 and y = 1.5, from the origin: each ray
    # meets x = 2 at 2 / cos(a) and y = 1.5 at 1.5 / sin(a); the nearer is its echo.
    prof = one_sensor(0.0, 0.0, 45.0)
    ws = walls((2.0, -5.0, 2.0, 1.5), (-5.0, 1.5, 2.0, 1.5))
    hits = []
    for a in ray_angles_deg(45.0):
        rad = math.radians(a)
        hits.append(min(2.0 / math.cos(rad), 1.5 / math.sin(rad)))
    assert reading(prof, (0.0, 0.0, 0.0), ws) == pytest.approx(min(hits), abs=1e-12)


def test_grazing_wall_beyond_the_specular_limit_reads_max_range() -> None:
    # A wall along y = 0.5 beside a sensor facing +x: the steepest ray (12.5 degrees) meets it
    # at 0.5 / sin(12.5 deg) = 2.31 m with an incidence of 77.5 degrees from the normal.
    prof = one_sensor(0.0, 0.0, 0.0)
    ws = walls((-5.0, 0.5, 5.0, 0.5))
    assert reading(prof, (0.0, 0.0, 0.0), ws, specular_deg=65.0) == 5.0
    steep = 0.5 / math.sin(math.radians(12.5))
    assert reading(prof, (0.0, 0.0, 0.0), ws, specular_deg=80.0) == pytest.approx(steep, 1e-12)


def test_range_limits_clamp() -> None:
    prof = one_sensor(0.0, 0.0, 0.0)
    assert reading(prof, (0.0, 0.0, 0.0), walls((0.1, -1.0, 0.1, 1.0))) == 0.15
    assert reading(prof, (0.0, 0.0, 0.0), walls((6.0, -1.0, 6.0, 1.0))) == 5.0
    assert reading(prof, (0.0, 0.0, 0.0), walls((-6.0, -1.0, -6.0, 1.0))) == 5.0  # behind


def test_noise_is_added_to_echoes_only() -> None:
    prof = one_sensor(0.0, 0.0, 0.0)
    sonar = SonarArray.from_profile(prof, SonarModel(noise_std=0.05))
    near = sonar.readings(np.array([2.0]), np.array([0.03]))
    far = sonar.readings(np.array([np.inf]), np.array([0.03]))
    assert near[0] == pytest.approx(2.03) and far[0] == 5.0


def test_pedestrian_echo() -> None:
    # A pedestrian (radius 0.25) centred 3 m ahead: the axis ray reaches it after 2.75 m.
    prof = one_sensor(0.0, 0.0, 0.0)
    sonar = SonarArray.from_profile(prof, NO_NOISE)
    echo = sonar.echoes(0.0, 0.0, 0.0, walls(), np.array([[3.0, 0.0]]), 0.25)
    assert echo[0] == pytest.approx(2.75, abs=1e-12)


def test_p3dx_max_range_centre_distances_match_the_profile(p3dx: Profile) -> None:
    sonar = SonarArray.from_profile(p3dx, NO_NOISE)
    d = sonar.centre_distances(np.full(16, 5.0))
    assert d[3] == pytest.approx(5.168, abs=5e-4)  # SPEC.md section 2
    np.testing.assert_allclose(d, p3dx.upper_bounds, rtol=1e-6)
    assert sonar.rays_per_tick == 16 * 7


def test_fast_path_equals_the_reference_caster(p3dx: Profile) -> None:
    rng = np.random.default_rng(5)
    sonar = SonarArray.from_profile(p3dx, NO_NOISE)
    for _ in range(60):
        ws = WallSet.from_segments(rng.uniform(-4, 4, (int(rng.integers(1, 50)), 4)))
        pose = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-4, 4)))
        np.testing.assert_allclose(
            sonar.echoes(*pose, ws), sonar.echoes_reference(*pose, ws), rtol=1e-9, atol=1e-12
        )


def test_cast_rays_and_wall_grid() -> None:
    ws = walls((1.0, -1.0, 1.0, 1.0), (3.0, -1.0, 3.0, 1.0))
    t = cast_rays(np.zeros(3), np.zeros(3), np.array([1.0, -1.0, 0.0]), np.zeros(3), ws)
    assert t.tolist() == [1.0, math.inf, math.inf]
    grid = WallGrid(ws, cell=1.0, reach=1.0)
    assert sorted(grid.near(0.2, 0.0).index.tolist()) == [0]
    assert sorted(grid.near(2.0, 0.0).index.tolist()) == [0, 1]


def test_footprint_collisions() -> None:
    fp = P3DX.footprint  # x from -0.245 to 0.210, y from -0.1905 to 0.1905
    assert rect_hits_walls(0.0, 0.0, 0.0, fp, walls((0.2, -1.0, 0.2, 1.0)))[0]
    assert not rect_hits_walls(0.0, 0.0, 0.0, fp, walls((0.22, -1.0, 0.22, 1.0)))[0]
    assert rect_hits_walls(0.0, 0.0, 0.0, fp, walls((0.0, 0.0, 0.05, 0.05)))[0]  # inside
    # Turned 90 degrees, the front is at y = 0.210.
    assert rect_hits_walls(0.0, 0.0, math.pi / 2, fp, walls((-1.0, 0.2, 1.0, 0.2)))[0]
    assert rect_clearance(0.0, 0.0, 0.0, fp, walls((0.5, -1.0, 0.5, 1.0))) == pytest.approx(0.29)
    circles = np.array([[0.0, 0.4], [0.0, 0.5]])
    assert rect_hits_circles(0.0, 0.0, 0.0, fp, circles, 0.25).tolist() == [True, False]


def test_kinematics_arc() -> None:
    # A quarter circle of radius 1: v = 1, w = pi / 2 for one second.
    x, y, th = step(0.0, 0.0, 0.0, 1.0, math.pi / 2, 1.0)
    assert (x, y, th) == pytest.approx((2 / math.pi, 2 / math.pi, math.pi / 2))
    assert step(0.0, 0.0, 0.0, 0.4, 0.0, 0.1) == pytest.approx((0.04, 0.0, 0.0))

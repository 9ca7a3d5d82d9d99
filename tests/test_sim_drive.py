"""Driving the bundled map: the expert's loop, recovery episodes, pedestrians, collisions, replay.

Ground truth is recomputed here from the map and the recorded poses (footprint clearance,
route projection), independent of what the driver believed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest

from studkit.errors import RecordingError, UsageError
from studkit.profiles import Profile
from studkit.sim.drivers import Phase
from studkit.sim.geometry import WallSet, rect_clearance
from studkit.sim.maps import SimMap, load_map, parse_map
from studkit.sim.robot import P3DX
from studkit.sim.route import Route
from studkit.sim.run import RESET_GAP_S, SimRun, simulate
from studkit.sim.simlog import write_simlog
from studkit.sim.sonar import SonarModel

LOOP_MINUTES = 15.0  # one loop of the corridor map is 336 m, 14 minutes at 0.4 m/s


@pytest.fixture(scope="module")
def corridor() -> SimMap:
    return load_map("corridor")


@pytest.fixture(scope="module")
def loop(corridor: SimMap, p3dx: Profile) -> SimRun:
    """A full loop by the expert alone: no recovery, no pedestrians."""
    return simulate(corridor, p3dx, minutes=LOOP_MINUTES, seed=11, recovery=0.0)


@pytest.fixture(scope="module")
def recovering(corridor: SimMap, p3dx: Profile) -> SimRun:
    return simulate(corridor, p3dx, minutes=10.0, seed=4, recovery=0.6)


def clearance(sim_map: SimMap, pose: npt.NDArray[np.float64]) -> float:
    """Footprint-to-wall distance of one recorded pose, against every wall of the map."""
    ws = WallSet.from_segments(sim_map.walls)
    return rect_clearance(float(pose[0]), float(pose[1]), float(pose[2]), P3DX.footprint, ws)


def test_expert_never_collides_and_drives_smoothly(loop: SimRun) -> None:
    assert len(loop) == LOOP_MINUTES * 600
    assert not loop.collision.any() and (loop.segment == 0).all()
    assert np.all(np.diff(loop.t) == pytest.approx(0.1))
    assert np.abs(loop.angular).max() <= 1.0 + 1e-12
    # Rate-limited steering: at most 2 rad/s^2, i.e. 0.2 rad/s per tick.
    assert np.abs(np.diff(loop.angular)).max() <= 0.2 + 1e-9
    # It starts at rest and cruises at the paper's 0.4 m/s.
    assert loop.linear[0] == pytest.approx(0.05) and np.median(loop.linear) == pytest.approx(0.4)


def test_expert_keeps_clear_of_walls(loop: SimRun, corridor: SimMap) -> None:
    sample = loop.pose[::25]
    worst = min(clearance(corridor, p) for p in sample)
    assert worst > 0.1


def test_full_loop_visits_every_scene(loop: SimRun, corridor: SimMap) -> None:
    visited = set(loop.scene_names)
    assert "" not in visited
    assert visited == set(corridor.scene_names)
    # The robot went round: it ends near where it started, having driven the loop's length.
    route = Route(corridor.route)
    travelled = float(np.sum(np.hypot(*np.diff(loop.pose[:, :2], axis=0).T)))
    assert travelled > route.length


def _episodes(run: SimRun) -> list[tuple[int, int]]:
    rec = run.recovery.astype(np.int8)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], rec, [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def test_recovery_approaches_a_wall_and_comes_back(recovering: SimRun, corridor: SimMap) -> None:
    episodes = _episodes(recovering)
    assert len(episodes) >= 8
    route = Route(corridor.route)
    approached = 0
    for a, b in episodes:
        phases = set(recovering.phase[a:b].tolist())
        assert phases == {Phase.PERTURB, Phase.CORRECT}
        before = clearance(corridor, recovering.pose[a - 1])
        during = min(clearance(corridor, p) for p in recovering.pose[a:b])
        # The sonars see it too: the nearest echo of the ring drops.
        sonar_before = float(recovering.ranges[a - 1].min())
        sonar_during = float(recovering.ranges[a:b].min())
        if before - during > 0.15 and sonar_before - sonar_during > 0.1:
            approached += 1
        if b < len(recovering):
            # Back on the centreline, heading along the route, when the episode ends.
            x, y, th = recovering.pose[b]
            p = route.project(float(x), float(y))
            assert abs(p.lateral) < 0.15
            herr = math.atan2(math.sin(th - p.heading), math.cos(th - p.heading))
            assert abs(herr) < 0.15
    assert approached >= 0.7 * len(episodes)
    assert not recovering.collision.any()


def test_recovery_fraction_scales_episodes(corridor: SimMap, p3dx: Profile) -> None:
    none = simulate(corridor, p3dx, minutes=3.0, seed=4, recovery=0.0)
    assert not none.recovery.any()
    with pytest.raises(UsageError, match="--recovery"):
        simulate(corridor, p3dx, minutes=1.0, recovery=1.5)


def test_pedestrians_are_seen_by_the_sonars(corridor: SimMap, p3dx: Profile) -> None:
    quiet = SonarModel(noise_std=0.0)
    alone = simulate(corridor, p3dx, minutes=4.0, seed=2, recovery=0.0, sonar=quiet)
    crowd = simulate(corridor, p3dx, minutes=4.0, seed=2, recovery=0.0, sonar=quiet, pedestrians=12)
    # Until the expert first reacts to someone the two runs share their poses exactly ...
    same = np.all(alone.pose == crowd.pose, axis=1)
    k = int(np.argmin(same)) if not same.all() else len(same)
    assert k > 0
    # ... and wherever the poses agree, a pedestrian can only shorten an echo.
    assert (crowd.transducer[:k] <= alone.transducer[:k] + 1e-12).all()
    assert (crowd.transducer[:k] < alone.transducer[:k] - 0.05).any()


def test_collision_ends_the_segment(corridor: SimMap, p3dx: Profile, tmp_path: Path) -> None:
    # Replay 1 m/s straight ahead from (5, 0) facing the side wall at y = 1: it hits the wall
    # after about 0.8 m, is reset onto the route, and the next segment starts.
    csv = tmp_path / "ram.csv"
    rows = ["t,linear,angular"] + [f"{k / 10:.1f},1.0,0.0" for k in range(30)]
    csv.write_text("\n".join(rows) + "\n", encoding="utf-8")
    run = simulate(
        corridor, p3dx, driver="replay", replay=csv, minutes=None, start=(5.0, 0.0, math.pi / 2)
    )
    hits = np.flatnonzero(run.collision)
    assert hits.size >= 1
    k = int(hits[0])
    assert 7 <= k <= 9  # 0.1 m per tick; the front (0.21 m) reaches y = 1 after about 0.8 m
    assert clearance(corridor, run.pose[k]) == 0.0
    assert run.segment[k] == 0 and run.segment[k + 1] == 1
    # The new segment starts on the route, in free space, facing along it.
    assert clearance(corridor, run.pose[k + 1]) > 0.3
    assert run.pose[k + 1][2] == pytest.approx(0.0, abs=1e-9)


def ring_map(*, blocked: bool) -> SimMap:
    """A 2 m corridor round a block (12 m x 6 m outside), optionally blocked by a cross wall
    at x = 6 m on its south side; the route is the corridor's centreline, 0.5 m steps."""
    walls = [
        (0, 0, 12000, 0), (12000, 0, 12000, 6000), (12000, 6000, 0, 6000), (0, 6000, 0, 0),
        (2000, 2000, 10000, 2000), (10000, 2000, 10000, 4000), (10000, 4000, 2000, 4000),
        (2000, 4000, 2000, 2000),
    ]  # fmt: skip
    if blocked:
        walls.append((6000, 0, 6000, 2000))
    corners = [(1000, 1000), (11000, 1000), (11000, 5000), (1000, 5000)]
    route: list[tuple[float, float]] = []
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1], strict=True):
        n = round(math.hypot(x1 - x0, y1 - y0) / 500)
        route += [(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n) for k in range(n)]
    lines = ["2D-Map", f"NumLines: {len(walls)}", 'Cairn: RobotHome 1500 1000 0 "" ICON ""']
    lines += [
        f'Cairn: RoutePoint {x:.0f} {y:.0f} 0 "" ICON "r{i:03d}"' for i, (x, y) in enumerate(route)
    ]
    lines += ["LINES", *(" ".join(map(str, w)) for w in walls), "DATA"]
    return parse_map("\n".join(lines) + "\n", origin="ring", name="ring")


def test_expert_collision_reset_leaves_a_time_gap(p3dx: Profile) -> None:
    open_ring = simulate(ring_map(blocked=False), p3dx, minutes=1.5, seed=1, recovery=0.0)
    assert not open_ring.collision.any()
    run = simulate(ring_map(blocked=True), p3dx, minutes=1.5, seed=1, recovery=0.0)
    hits = np.flatnonzero(run.collision)
    assert hits.size >= 1  # the cross wall cannot be passed: once per lap
    k = int(hits[0])
    x, y, _ = run.pose[k]
    assert 5.0 < x < 6.0 and y < 2.0  # at the cross wall
    assert run.segment[k + 1] == run.segment[k] + 1 == 1
    assert run.t[k + 1] - run.t[k] == pytest.approx(0.1 + RESET_GAP_S)
    # The new segment starts beyond the wall, on the route, and drives on.
    assert run.pose[k + 1][0] > 6.0 + P3DX.length_rear
    assert run.linear[k + 1] < run.linear[k + 20]


def test_replay_of_a_simlog_retraces_the_run(
    corridor: SimMap, p3dx: Profile, tmp_path: Path
) -> None:
    quiet = SonarModel(noise_std=0.0)
    run = simulate(corridor, p3dx, minutes=2.0, seed=8, recovery=0.5, sonar=quiet)
    log = write_simlog(run, tmp_path / "run.jsonl")
    again = simulate(corridor, p3dx, driver="replay", replay=log, minutes=None, sonar=quiet)
    assert len(again) == len(run)
    np.testing.assert_allclose(again.t, run.t)
    # Commands are logged with 6 decimals, so the replayed path drifts by far less than 1 mm.
    drift = np.hypot(*(again.pose[:, :2] - run.pose[:, :2]).T)
    assert drift.max() < 1e-3
    np.testing.assert_allclose(again.linear, np.round(run.linear, 6), atol=1e-12)


def test_replay_csv_errors(corridor: SimMap, p3dx: Profile, tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("t,linear,angular\n0.0,0.4,0.0\n0.1,fast,0.0\n", encoding="utf-8")
    with pytest.raises(RecordingError, match=r"bad\.csv: line 3: "):
        simulate(corridor, p3dx, driver="replay", replay=bad, minutes=None)
    back = tmp_path / "back.csv"
    back.write_text("0.5,0.4,0.0\n0.4,0.4,0.0\n", encoding="utf-8")
    with pytest.raises(RecordingError, match="line 2: time goes backwards"):
        simulate(corridor, p3dx, driver="replay", replay=back, minutes=None)
    with pytest.raises(UsageError, match="--replay FILE"):
        simulate(corridor, p3dx, driver="replay")

"""The ARIA map reader on the reference maps and on broken maps; the bundled corridor map."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from studkit.profiles import Profile
from studkit.sim import corridor
from studkit.sim.errors import MapError, StartPoseError
from studkit.sim.maps import bundled_map_path, load_map, parse_map, read_map
from studkit.sim.route import Route
from studkit.sim.run import simulate

REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "aria-maps"
REFERENCE_MAPS = sorted(REFERENCE.glob("*.map")) if REFERENCE.is_dir() else []
needs_reference = pytest.mark.skipif(not REFERENCE_MAPS, reason=f"no reference maps at {REFERENCE}")


def _declared(text: str, key: str) -> list[float]:
    m = re.search(rf"^{key}:\s*(.+)$", text, re.MULTILINE)
    assert m is not None, key
    return [float(v) for v in m.group(1).split()]


def _lines_section(text: str) -> list[list[float]]:
    lines = text.splitlines()
    start = lines.index("LINES") + 1
    end = lines.index("DATA") if "DATA" in lines else len(lines)
    return [[float(v) for v in ln.split()] for ln in lines[start:end] if ln.strip()]


@needs_reference
@pytest.mark.parametrize("path", REFERENCE_MAPS, ids=lambda p: p.name)
def test_reference_maps(path: Path) -> None:
    text = path.read_text("utf-8")
    m = read_map(path)
    (num_lines,) = _declared(text, "NumLines")
    assert m.n_walls == m.num_lines == int(num_lines)
    # Walls are the LINES section in metres, in file order.
    np.testing.assert_allclose(m.walls, np.array(_lines_section(text)) / 1000.0)
    lo = np.array(_declared(text, "LineMinPos")) / 1000.0
    hi = np.array(_declared(text, "LineMaxPos")) / 1000.0
    assert m.line_min == pytest.approx(tuple(lo)) and m.line_max == pytest.approx(tuple(hi))
    xy = m.walls.reshape(-1, 2)
    assert (xy >= lo - 1e-9).all() and (xy <= hi + 1e-9).all()
    assert len(m.sha256) == 64


@needs_reference
def test_reference_cairns() -> None:
    maze = read_map(REFERENCE / "Maze_0.map")
    assert maze.home == pytest.approx((0.0, 0.0, math.pi / 2))
    goal = next(c for c in maze.cairns if c.kind == "Goal")
    assert (goal.x, goal.y, goal.name) == (10.0, 12.0, "New Goal")
    easy = read_map(REFERENCE / "Maze_Easy.map")
    areas = [c for c in easy.cairns if c.kind == "ForbiddenArea"]
    assert areas and all(c.area is not None for c in areas)
    assert read_map(REFERENCE / "Map1.map").home is None


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.map"
    path.write_text(text, encoding="utf-8")
    return path


GOOD_HEADER = "2D-Map\nLineMinPos: 0 0\nLineMaxPos: 1000 1000\nNumLines: 1\n"


@pytest.mark.parametrize(
    ("text", "line", "fragment"),
    [
        (GOOD_HEADER + "DATA\n", 5, "no LINES section"),
        (GOOD_HEADER + "LINES\n0 0 1000 x1\nDATA\n", 6, "'x1' is not a number"),
        (GOOD_HEADER + "LINES\n0 0 1000\n", 6, "needs 4 numbers"),
        ("2D-Map\nLINES\nDATA\n", 3, "holds no walls"),
        (GOOD_HEADER.replace("NumLines: 1", "NumLines: 2") + "LINES\n0 0 1 1\n", 4, "NumLines"),
        ("hello\nLINES\n0 0 1 1\n", 1, "not an ARIA map"),
        (GOOD_HEADER + 'Cairn: RobotHome 0 zero 0 "" ICON ""\nLINES\n0 0 1 1\n', 5, "not a number"),
        (GOOD_HEADER + 'Cairn: Scene 0 0 0 "" ICON "a"\nLINES\n0 0 1 1\n', 5, "no rectangle"),
        (GOOD_HEADER + "LINES\n0 0 1 nan\n", 6, "not a finite number"),
        ("", 1, "empty file"),
    ],
)
def test_bad_maps(tmp_path: Path, text: str, line: int, fragment: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(MapError) as info:
        read_map(path)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: line {line}: "), msg
    assert fragment in msg, msg
    assert info.value.exit_code == 2 and isinstance(info.value, ValueError)


def test_missing_and_unknown_maps(tmp_path: Path) -> None:
    with pytest.raises(MapError, match="no such map file"):
        read_map(tmp_path / "absent.map")
    with pytest.raises(MapError, match="unknown map 'nowhere'; bundled maps: corridor"):
        load_map("nowhere")


def test_bundled_map_is_what_the_generator_writes() -> None:
    shipped = bundled_map_path("corridor").read_text("utf-8")
    assert shipped == corridor.render()


def test_bundled_map_scenes_and_route() -> None:
    m = load_map("corridor")
    names = m.scene_names
    assert len(names) >= 30 and len(set(names)) == len(names)
    for kind in (
        "straight-1.6m", "straight-2.0m", "straight-2.5m", "straight-3.0m", "corner-left",
        "corner-right", "t-junction", "crossing", "door-open-left", "door-open-right", "niche",
        "dead-end", "hall-open", "hall-pillars", "pillar", "narrowing",
    ):  # fmt: skip
        assert any(kind in n for n in names), kind
    assert m.home == (0.0, 0.0, 0.0)
    route = Route(m.route)
    # Every route point lies in a scene: a full loop tags every tick.
    assert (m.scene_index(m.route) >= 0).all()
    # The loop closes: consecutive points are at most 0.5 m apart, the last next to the first.
    gaps = np.hypot(*np.diff(np.vstack([m.route, m.route[:1]]), axis=0).T)
    assert gaps.max() <= 0.5 + 1e-9 and route.length > 300.0


def test_parse_scene_and_route_objects() -> None:
    text = (
        "2D-Map\nNumLines: 1\n"
        'Cairn: Scene 500 500 0 "a box" ICON "box" 0 0 1000 2000\n'
        'Cairn: RoutePoint 100 0 0 "" ICON "route-1"\n'
        'Cairn: RoutePoint 0 0 0 "" ICON "route-0"\n'
        "LINES\n0 0 1000 0\nDATA\n10 20\n"
    )
    m = parse_map(text, origin="mem", name="mem")
    (s,) = m.scenes
    assert (s.name, s.x_min, s.y_min, s.x_max, s.y_max, s.description) == (
        "box",
        0.0,
        0.0,
        1.0,
        2.0,
        "a box",
    )
    assert m.route.tolist() == [[0.0, 0.0], [0.1, 0.0]]
    assert m.points.tolist() == [[0.01, 0.02]]
    assert m.scene_at(0.5, 1.5) == "box" and m.scene_at(2.0, 0.0) == ""


def test_start_pose_inside_a_wall_is_refused(p3dx: Profile) -> None:
    m = load_map("corridor")
    # The corridor's first wall runs along y = -1; a robot centred 0.1 m from it overlaps it.
    with pytest.raises(StartPoseError) as info:
        simulate(m, p3dx, minutes=0.1, start=(5.0, -0.9, 0.0))
    msg = str(info.value)
    assert "\n" not in msg and "overlaps wall" in msg and "(5.000, -0.900)" in msg

"""ARIA / MobileSim `.map` files: walls, cairns, the robot's home, named scenes and a route.

The format is text in millimetres and degrees: a `2D-Map` line, header lines `Key: values`
(`LineMinPos: x y`, `LineMaxPos: x y`, `NumLines: N`, `Cairn: ...` objects; `MapInfo:`,
`MetaInfo:`, `RouteInfo:`, `SchedInfo:` and unknown keys are ignored), a `LINES` section of wall
segments `x1 y1 x2 y2` and a `DATA` section of points `x y`. A cairn reads
`Cairn: Type x y heading "description" ICON "name"`, an area cairn adds its rectangle
`x1 y1 x2 y2`. studkit's own map adds two object types (declared with `MapInfo:` lines, so
MobileSim and MobileEyes show them): `Scene` areas name the scene regions and `RoutePoint`
points, in name order, make the closed loop the expert drives. Everything is converted to metres
and radians on reading.
"""

from __future__ import annotations

import hashlib
import math
import shlex
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from studkit.sim.errors import MapError
from studkit.sim.geometry import F64

__all__ = [
    "BUNDLED_MAPS",
    "Cairn",
    "Scene",
    "SimMap",
    "bundled_map_path",
    "load_map",
    "parse_map",
    "read_map",
]

MM = 0.001
BUNDLED_MAPS: tuple[str, ...] = ("corridor",)
SCENE_TYPE = "Scene"
ROUTE_TYPE = "RoutePoint"
HOME_TYPE = "RobotHome"
_IGNORED_KEYS = frozenset({"MapInfo", "MetaInfo", "RouteInfo", "SchedInfo", "TaskInfo"})


@dataclass(frozen=True)
class Cairn:
    """One ARIA map object, in metres and degrees as read."""

    kind: str
    x: float
    y: float
    heading_deg: float
    description: str
    name: str
    area: tuple[float, float, float, float] | None
    """`(x1, y1, x2, y2)` of an area object, else None."""
    line: int


@dataclass(frozen=True)
class Scene:
    """A named scene region: an axis-aligned rectangle in metres."""

    name: str
    x_min: float
    y_min: float
    x_max: float
    y_max: float
    description: str = ""

    def contains(self, x: float, y: float) -> bool:
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max

    @property
    def centre(self) -> tuple[float, float]:
        return (0.5 * (self.x_min + self.x_max), 0.5 * (self.y_min + self.y_max))


@dataclass(frozen=True, eq=False)
class SimMap:
    """A map as the simulator uses it. Walls are `(W, 4)` float64 `x1 y1 x2 y2` in metres."""

    name: str
    source: str
    sha256: str
    walls: F64
    points: F64
    line_min: tuple[float, float] | None
    line_max: tuple[float, float] | None
    num_lines: int | None
    """`NumLines:` as declared (None when the header has none)."""
    resolution: float | None
    cairns: tuple[Cairn, ...]
    home: tuple[float, float, float] | None
    """`RobotHome` pose `(x, y, theta)`, metres and radians, or None."""
    scenes: tuple[Scene, ...]
    route: F64
    """`(R, 2)` route points in order, metres; empty when the map has none."""

    @property
    def n_walls(self) -> int:
        return int(self.walls.shape[0])

    @property
    def scene_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.scenes)

    def bounds(self) -> tuple[float, float, float, float]:
        """`(x_min, y_min, x_max, y_max)` of the walls."""
        w = self.walls
        xs = np.concatenate([w[:, 0], w[:, 2]])
        ys = np.concatenate([w[:, 1], w[:, 3]])
        return float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max())

    def scene_at(self, x: float, y: float) -> str:
        """Name of the first scene (in file order) holding the point; "" when none does."""
        for s in self.scenes:
            if s.contains(x, y):
                return s.name
        return ""

    def scene_index(self, xy: F64) -> np.ndarray[tuple[int], np.dtype[np.int32]]:
        """Per point (N, 2): index into :attr:`scenes` of the first scene holding it, or -1."""
        out = np.full(xy.shape[0], -1, dtype=np.int32)
        for i in range(len(self.scenes) - 1, -1, -1):
            s = self.scenes[i]
            inside = (
                (xy[:, 0] >= s.x_min)
                & (xy[:, 0] <= s.x_max)
                & (xy[:, 1] >= s.y_min)
                & (xy[:, 1] <= s.y_max)
            )
            out[inside] = i
        return out


class _Parser:
    """One pass over the lines of a map; every error names the origin and the line number."""

    def __init__(self, origin: str) -> None:
        self.origin = origin

    def fail(self, lineno: int, what: str) -> MapError:
        return MapError(f"{self.origin}: line {lineno}: {what}")

    def numbers(self, lineno: int, fields: list[str], count: int, what: str) -> list[float]:
        if len(fields) != count:
            msg = f"{what} needs {count} numbers, found {len(fields)}: {' '.join(fields)!r}"
            raise self.fail(lineno, msg)
        out = []
        for f in fields:
            try:
                v = float(f)
            except ValueError:
                raise self.fail(lineno, f"{what}: {f!r} is not a number") from None
            if not math.isfinite(v):
                raise self.fail(lineno, f"{what}: {f!r} is not a finite number")
            out.append(v)
        return out

    def cairn(self, lineno: int, rest: str) -> Cairn:
        try:
            tok = shlex.split(rest, posix=True)
        except ValueError as err:
            raise self.fail(lineno, f"Cairn: cannot split its fields ({err})") from None
        if len(tok) < 7:
            msg = (
                'Cairn: expected \'Type x y heading "description" ICON "name"\', '
                f"found {len(tok)} fields"
            )
            raise self.fail(lineno, msg)
        x, y, th = self.numbers(lineno, tok[1:4], 3, f"Cairn {tok[0]}")
        area = None
        if len(tok) > 7:
            x1, y1, x2, y2 = self.numbers(lineno, tok[7:], 4, f"Cairn {tok[0]} area")
            area = (x1 * MM, y1 * MM, x2 * MM, y2 * MM)
        return Cairn(tok[0], x * MM, y * MM, th, tok[4], tok[6], area, lineno)


def parse_map(text: str, *, origin: str, name: str, sha256: str = "") -> SimMap:
    """A map from the text of a `.map` file; `origin` names it in error messages."""
    p = _Parser(origin)
    lines = text.splitlines()
    first = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if first is None:
        raise MapError(f"{origin}: line 1: empty file, not an ARIA map")
    if not lines[first].strip().startswith("2D-Map"):
        msg = f"not an ARIA map: the first line is {lines[first].strip()[:40]!r}, not '2D-Map'"
        raise p.fail(first + 1, msg)
    header: dict[str, tuple[int, list[float]]] = {}
    cairns: list[Cairn] = []
    walls: list[list[float]] = []
    points: list[list[float]] = []
    section = "header"
    saw_lines = False
    numeric = {"LineMinPos": 2, "LineMaxPos": 2, "MinPos": 2, "MaxPos": 2, "NumLines": 1}
    numeric.update({"NumPoints": 1, "Resolution": 1})
    for i in range(first + 1, len(lines)):
        lineno = i + 1
        ln = lines[i].strip()
        if not ln:
            continue
        if ln == "LINES":
            section, saw_lines = "lines", True
            continue
        if ln == "DATA":
            section = "data"
            continue
        if section == "lines":
            walls.append(p.numbers(lineno, ln.split(), 4, "wall"))
            continue
        if section == "data":
            points.append(p.numbers(lineno, ln.split(), 2, "data point"))
            continue
        key, sep, rest = ln.partition(":")
        if not sep:
            raise p.fail(lineno, f"expected 'Key: value' in the header, found {ln[:40]!r}")
        key = key.strip()
        if key == "Cairn":
            cairns.append(p.cairn(lineno, rest))
        elif key in numeric:
            header[key] = (lineno, p.numbers(lineno, rest.split(), numeric[key], key))
        # MapInfo, MetaInfo, RouteInfo, SchedInfo and unknown keys carry nothing we use.
    last = len(lines)
    if not saw_lines:
        raise MapError(f"{origin}: line {last}: no LINES section, so the map has no walls")
    if not walls:
        raise MapError(f"{origin}: line {last}: the LINES section holds no walls")
    num_lines = None
    if "NumLines" in header:
        lineno, (declared,) = header["NumLines"]
        num_lines = int(declared)
        if num_lines != declared or num_lines != len(walls):
            msg = f"NumLines says {declared:g} but the LINES section holds {len(walls)} walls"
            raise p.fail(lineno, msg)
    w = np.array(walls, dtype=np.float64) * MM
    pts = np.array(points, dtype=np.float64).reshape(-1, 2) * MM
    return SimMap(
        name=name,
        source=origin,
        sha256=sha256,
        walls=w,
        points=pts,
        line_min=_pair(header.get("LineMinPos")),
        line_max=_pair(header.get("LineMaxPos")),
        num_lines=num_lines,
        resolution=header["Resolution"][1][0] if "Resolution" in header else None,
        cairns=tuple(cairns),
        home=_home(cairns),
        scenes=_scenes(p, cairns),
        route=_route(cairns),
    )


def _pair(entry: tuple[int, list[float]] | None) -> tuple[float, float] | None:
    if entry is None:
        return None
    a, b = entry[1]
    return (a * MM, b * MM)


def _home(cairns: list[Cairn]) -> tuple[float, float, float] | None:
    for c in cairns:
        if c.kind == HOME_TYPE:
            return (c.x, c.y, math.radians(c.heading_deg))
    return None


def _scenes(p: _Parser, cairns: list[Cairn]) -> tuple[Scene, ...]:
    out: list[Scene] = []
    seen: dict[str, int] = {}
    for c in cairns:
        if c.kind != SCENE_TYPE:
            continue
        if c.area is None:
            raise p.fail(c.line, f"Scene {c.name!r} has no rectangle (x1 y1 x2 y2)")
        if c.heading_deg != 0.0:
            raise p.fail(c.line, f"Scene {c.name!r} is rotated; scene areas must have heading 0")
        if not c.name:
            raise p.fail(c.line, "a Scene needs a name")
        if c.name in seen:
            raise p.fail(
                c.line, f"Scene {c.name!r} is defined twice (first at line {seen[c.name]})"
            )
        seen[c.name] = c.line
        x1, y1, x2, y2 = c.area
        out.append(Scene(c.name, min(x1, x2), min(y1, y2), max(x1, x2), max(y1, y2), c.description))
    return tuple(out)


def _route(cairns: list[Cairn]) -> F64:
    pts = sorted((c.name, c.x, c.y) for c in cairns if c.kind == ROUTE_TYPE)
    return np.array([[x, y] for _, x, y in pts], dtype=np.float64).reshape(-1, 2)


def read_map(path: Path, *, display: str | None = None) -> SimMap:
    """Read an ARIA `.map` file."""
    origin = display or str(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise MapError(f"{origin}: no such map file") from None
    except OSError as err:
        raise MapError(f"{origin}: cannot read the map ({err.strerror or err})") from err
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")  # ARIA writes the platform's 8-bit encoding
    return parse_map(text, origin=origin, name=path.stem, sha256=hashlib.sha256(data).hexdigest())


def bundled_map_path(name: str) -> Path:
    """Where a map shipped with studkit lives (`corridor`)."""
    if name not in BUNDLED_MAPS:
        known = ", ".join(BUNDLED_MAPS)
        raise MapError(f"unknown map {name!r}; bundled maps: {known}, or pass a .map file")
    return Path(str(resources.files("studkit.maps").joinpath(f"{name}.map")))


def load_map(name_or_path: str | Path) -> SimMap:
    """A bundled map by name (`corridor`) or an ARIA `.map` file by path."""
    text = str(name_or_path)
    path = Path(name_or_path)
    if isinstance(name_or_path, Path) or path.suffix == ".map" or path.exists():
        return read_map(path)
    return read_map(bundled_map_path(text), display=f"{text} (bundled map)")

"""Build an ARIA map from a floor plan: free rectangles in, wall segments, scenes and route out.

A plan is a union of free (floor) rectangles minus solid ones (pillars, cabinets), plus extra
segments (open door leaves). Its walls are the boundary of the free area, found exactly on a
50 mm raster (every rectangle edge lies on it) and merged into maximal straight segments. A
:class:`Turtle` lays corridors piece by piece, so a layout reads as a drive: straight, turn,
junction, hall; each piece adds its floor, its route points and, inside a `scene` block, its
part of a named scene rectangle.

Coordinates are integer millimetres inside, metres in the Turtle's arguments.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from studkit.sim.maps import ROUTE_TYPE, SCENE_TYPE

__all__ = ["Box", "Plan", "Turtle", "boundary_walls", "render_aria"]

GRID_MM = 50
Box = tuple[int, int, int, int]
"""(x_min, y_min, x_max, y_max) in millimetres."""

_DIRS = ((1, 0), (0, 1), (-1, 0), (0, -1))  # east, north, west, south


def mm(metres: float) -> int:
    """Metres to millimetres on the 50 mm raster (anything else is a layout bug)."""
    v = round(metres * 1000)
    if v % GRID_MM:
        msg = f"{metres} m is not on the {GRID_MM} mm raster"
        raise ValueError(msg)
    return int(v)


@dataclass
class Plan:
    """Everything a layout produces, before it becomes walls."""

    floor: list[tuple[Box, int]] = field(default_factory=list)
    """Free rectangles with the piece that owns them."""
    solid: list[Box] = field(default_factory=list)
    segments: list[tuple[int, int, int, int]] = field(default_factory=list)
    scenes: list[tuple[str, Box, str]] = field(default_factory=list)
    route: list[tuple[float, float, str]] = field(default_factory=list)
    """Route points (mm) with the scene each belongs to."""
    home: tuple[float, float, float] = (0.0, 0.0, 0.0)


def boundary_walls(plan: Plan) -> list[tuple[int, int, int, int]]:
    """Wall segments (mm) bounding the free area, merged along straight runs, sorted."""
    boxes = [b for b, _ in plan.floor]
    x0 = min(b[0] for b in boxes) - 2 * GRID_MM
    y0 = min(b[1] for b in boxes) - 2 * GRID_MM
    x1 = max(b[2] for b in boxes) + 2 * GRID_MM
    y1 = max(b[3] for b in boxes) + 2 * GRID_MM
    nx, ny = (x1 - x0) // GRID_MM, (y1 - y0) // GRID_MM
    free = np.zeros((nx, ny), dtype=bool)

    def cells(b: Box) -> tuple[slice, slice]:
        return (
            slice((b[0] - x0) // GRID_MM, (b[2] - x0) // GRID_MM),
            slice((b[1] - y0) // GRID_MM, (b[3] - y0) // GRID_MM),
        )

    for b in boxes:
        free[cells(b)] = True
    for b in plan.solid:
        free[cells(b)] = False
    out: list[tuple[int, int, int, int]] = []
    # Vertical walls at x = x0 + i * GRID between columns i - 1 and i; horizontal likewise.
    for axis in (0, 1):
        grid = free if axis == 0 else free.T
        change = grid[1:, :].astype(np.int8) - grid[:-1, :].astype(np.int8)  # +1: free after
        for i in np.flatnonzero(change.any(axis=1)):
            row = change[i]
            for sign in (1, -1):
                on = np.concatenate([[False], row == sign, [False]])
                edges = np.flatnonzero(on[1:] != on[:-1])
                for a, b in zip(edges[::2], edges[1::2], strict=True):
                    c = (int(i) + 1) * GRID_MM
                    lo, hi = int(a) * GRID_MM, int(b) * GRID_MM
                    if axis == 0:
                        out.append((x0 + c, y0 + lo, x0 + c, y0 + hi))
                    else:
                        out.append((x0 + lo, y0 + c, x0 + hi, y0 + c))
    out.extend(plan.segments)
    return sorted(out)


def _fmt(v: float) -> str:
    return str(round(v))


def render_aria(plan: Plan, *, title: str) -> str:
    """The plan as ARIA map text: header, cairns (home, scenes, route points), LINES, DATA."""
    walls = boundary_walls(plan)
    xs = [w[0] for w in walls] + [w[2] for w in walls]
    ys = [w[1] for w in walls] + [w[3] for w in walls]
    hx, hy, hth = plan.home
    lines = [
        "2D-Map",
        f"LineMinPos: {min(xs)} {min(ys)}",
        f"LineMaxPos: {max(xs)} {max(ys)}",
        f"NumLines: {len(walls)}",
        "LinesAreSorted: true",
        f'MapInfo: SectorType "Name={SCENE_TYPE}" "Label=Scene" "Desc=a named scene region '
        f'({title})" "Shape=Plain" "Color0=0x4060ff"',
        f'MapInfo: GoalType "Name={ROUTE_TYPE}" "Label=Route point" "Desc=the closed loop the '
        'studkit expert drives, in name order" "Color0=0x00a000"',
        f'MetaInfo: Title "{title}"',
        f'Cairn: RobotHome {_fmt(hx)} {_fmt(hy)} {hth:.6f} "" ICON ""',
    ]
    for name, (bx0, by0, bx1, by1), desc in plan.scenes:
        cx, cy = (bx0 + bx1) // 2, (by0 + by1) // 2
        lines.append(
            f'Cairn: {SCENE_TYPE} {cx} {cy} 0.000000 "{desc}" ICON "{name}" {bx0} {by0} {bx1} {by1}'
        )
    width = len(str(len(plan.route)))
    for i, (x, y, _) in enumerate(plan.route):
        lines.append(
            f'Cairn: {ROUTE_TYPE} {_fmt(x)} {_fmt(y)} 0.000000 "" ICON "route-{i:0{width}d}"'
        )
    lines.append("LINES")
    lines.extend(f"{a} {b} {c} {d}" for a, b, c, d in walls)
    lines.append("DATA")
    return "\n".join(lines) + "\n"


@dataclass
class Turtle:
    """Lays corridor pieces along a drive; positions in mm, headings as 0..3 (E, N, W, S)."""

    plan: Plan = field(default_factory=Plan)
    x: int = 0
    y: int = 0
    heading: int = 0
    width: float = 2.0
    route_step: float = 0.5
    piece: int = 0
    _scene: str | None = None
    _scene_boxes: list[Box] = field(default_factory=list)
    _scene_desc: str = ""

    # -- frames

    @property
    def u(self) -> tuple[int, int]:
        return _DIRS[self.heading % 4]

    @property
    def v(self) -> tuple[int, int]:
        return _DIRS[(self.heading + 1) % 4]

    def at(self, a: float, b: float) -> tuple[float, float]:
        """World point (mm) at `a` metres ahead and `b` metres to the left of the turtle."""
        (ux, uy), (vx, vy) = self.u, self.v
        return (self.x + 1000 * (a * ux + b * vx), self.y + 1000 * (a * uy + b * vy))

    def box(self, a0: float, a1: float, b0: float, b1: float) -> Box:
        """World box (mm) spanning `a0..a1` ahead and `b0..b1` to the left, on the raster."""
        (ux, uy), (vx, vy) = self.u, self.v
        pts = [
            (self.x + mm(a) * ux + mm(b) * vx, self.y + mm(a) * uy + mm(b) * vy)
            for a in (a0, a1)
            for b in (b0, b1)
        ]
        return (
            min(p[0] for p in pts),
            min(p[1] for p in pts),
            max(p[0] for p in pts),
            max(p[1] for p in pts),
        )

    # -- bookkeeping

    def _floor(self, box: Box, *, main: bool = True) -> None:
        self.plan.floor.append((box, self.piece))
        if main and self._scene is not None:
            self._scene_boxes.append(box)

    def _route(self, pts: list[tuple[float, float]]) -> None:
        for x, y in pts:
            self.plan.route.append((x, y, self._scene or ""))

    def _advance(self, a: float, b: float = 0.0) -> None:
        x, y = self.at(a, b)
        self.x, self.y = round(x), round(y)

    def _line(self, a0: float, b0: float, a1: float, b1: float) -> list[tuple[float, float]]:
        """Route points from (a0, b0) to (a1, b1), local metres, every `route_step` at most."""
        n = max(1, math.ceil(math.hypot(a1 - a0, b1 - b0) / self.route_step))
        return [self.at(a0 + (a1 - a0) * k / n, b0 + (b1 - b0) * k / n) for k in range(1, n + 1)]

    def _arc(
        self, ca: float, cb: float, r: float, start_deg: float, sweep_deg: float
    ) -> list[tuple[float, float]]:
        """Route points on a circle around local (ca, cb); angles measured from +a towards +b."""
        n = max(2, math.ceil(abs(math.radians(sweep_deg)) * r / (0.5 * self.route_step)))
        out = []
        for k in range(1, n + 1):
            ang = math.radians(start_deg + sweep_deg * k / n)
            out.append(self.at(ca + r * math.cos(ang), cb + r * math.sin(ang)))
        return out

    @contextmanager
    def scene(self, name: str, description: str = "") -> Iterator[None]:
        """Pieces laid inside the block form the scene `name` (the box around their floors)."""
        self._scene, self._scene_boxes, self._scene_desc = name, [], description
        try:
            yield
        finally:
            boxes = self._scene_boxes
            bbox = (
                min(b[0] for b in boxes),
                min(b[1] for b in boxes),
                max(b[2] for b in boxes),
                max(b[3] for b in boxes),
            )
            self.plan.scenes.append((name, bbox, self._scene_desc))
            self._scene = None

    def _next_piece(self) -> None:
        self.piece += 1

    # -- pieces

    def straight(
        self,
        length: float,
        width: float | None = None,
        *,
        shift: tuple[float, float, float, float] | None = None,
    ) -> None:
        """A straight corridor. `shift=(start, end, offset, ramp)` moves the route sideways
        by `offset` between `start` and `end` metres, easing in and out over `ramp` metres."""
        self._next_piece()
        w = self.width = width if width is not None else self.width
        self._floor(self.box(0, length, -w / 2, w / 2))
        if shift is None:
            self._route(self._line(0, 0, length, 0))
        else:
            s0, s1, off, ramp = shift
            n = max(1, math.ceil(length / (0.5 * self.route_step)))
            pts = []
            for k in range(1, n + 1):
                a = length * k / n
                if a <= s0 - ramp or a >= s1 + ramp:
                    f = 0.0
                elif s0 <= a <= s1:
                    f = 1.0
                else:
                    d = (s0 - a) if a < s0 else (a - s1)
                    f = 0.5 * (1 + math.cos(math.pi * d / ramp))
                pts.append(self.at(a, off * f))
            self._route(pts)
        self._advance(length)

    def turn(
        self, side: str, *, stub: float = 0.0, ahead: float = 0.0, width: float | None = None
    ) -> None:
        """A corner (`side` 'left' or 'right'); `stub` metres of dead-end arm on the other side
        make it a T-junction, `ahead` metres straight on make it a crossing."""
        self._next_piece()
        w = self.width
        wo = width if width is not None else w  # width of the corridor after the turn
        sgn = 1.0 if side == "left" else -1.0
        self._floor(self.box(0, wo, -w / 2, w / 2))
        if stub:
            b = -sgn * w / 2
            self._floor(self.box(0, wo, b, b - sgn * stub), main=False)
        if ahead:
            self._floor(self.box(wo, wo + ahead, -w / 2, w / 2), main=False)
        # Arc tangent to the way in (b = 0) and the way out (a = wo / 2), inside both widths.
        r = min(w, wo) / 2
        route = self._line(0, 0, wo / 2 - r, 0) if wo / 2 - r > 0 else []
        route += self._arc(wo / 2 - r, sgn * r, r, -90.0 * sgn, 90.0 * sgn)
        if w / 2 - r > 0:
            route += self._line(wo / 2, sgn * r, wo / 2, sgn * w / 2)
        self._route(route)
        self._advance(wo / 2, sgn * w / 2)
        self.heading = (self.heading + (1 if sgn > 0 else -1)) % 4
        self.width = wo

    def junction(self, *, left: float = 0.0, right: float = 0.0, arm: float = 2.0) -> None:
        """Pass straight through a junction of width `arm` with dead-end arms of the given
        lengths on the left and right (one arm: a T-junction passed by; both: a crossing)."""
        self._next_piece()
        w = self.width
        self._floor(self.box(0, arm, -w / 2, w / 2))
        if left:
            self._floor(self.box(0, arm, w / 2, w / 2 + left), main=False)
        if right:
            self._floor(self.box(0, arm, -w / 2 - right, -w / 2), main=False)
        self._route(self._line(0, 0, arm, 0))
        self._advance(arm)

    def niche(self, side: str, at: float, length: float, depth: float) -> None:
        """A recess in the wall of the last straight, `at` metres from its start."""
        w, sgn = self.width, 1.0 if side == "left" else -1.0
        back = self._last_length()
        b = sgn * w / 2
        self._floor(self.box(at - back, at - back + length, b, b + sgn * depth), main=False)

    def door(
        self,
        side: str,
        at: float,
        *,
        leaf: str,
        opening: float = 0.9,
        wall: float = 0.15,
        room: tuple[float, float] = (3.0, 3.0),
        angle_deg: float = 35.0,
    ) -> None:
        """A door `at` metres from the start of the last straight, into a room behind the wall.
        `leaf` is 'corridor' (opened into the corridor, hinged at the far jamb, pointing back
        at the robot), 'room' (opened flat into the room) or 'none'."""
        w, sgn = self.width, 1.0 if side == "left" else -1.0
        a0 = at - self._last_length()
        b = sgn * w / 2
        self._floor(self.box(a0, a0 + opening, b, b + sgn * wall), main=False)
        rl, rd = room
        ra0 = a0 + opening / 2 - rl / 2
        self._floor(self.box(ra0, ra0 + rl, b + sgn * wall, b + sgn * (wall + rd)), main=False)
        leaf_len = opening - 0.05
        if leaf == "corridor":
            ang = math.radians(angle_deg)
            hinge = self.at(a0 + opening, b)
            tip = self.at(
                a0 + opening - leaf_len * math.cos(ang), b - sgn * leaf_len * math.sin(ang)
            )
            self._segment(hinge, tip)
        elif leaf == "room":
            hinge = self.at(a0 + opening, b + sgn * wall)
            tip = self.at(a0 + opening, b + sgn * (wall + leaf_len))
            self._segment(hinge, tip)

    def cabinet(self, side: str, at: float, length: float, depth: float) -> None:
        """A solid block against the wall of the last straight (a cabinet, a vending machine)."""
        w, sgn = self.width, 1.0 if side == "left" else -1.0
        a0 = at - self._last_length()
        b = sgn * w / 2
        self.plan.solid.append(self.box(a0, a0 + length, b, b - sgn * depth))

    def post(self, at: float, b: float, size: float = 0.4) -> None:
        """A square pillar centred `at` metres from the start of the last straight, `b` left."""
        a = at - self._last_length()
        h = size / 2
        self.plan.solid.append(self.box(a - h, a + h, b - h, b + h))

    def hall(
        self,
        length: float,
        breadth: float,
        *,
        via: list[tuple[float, float]],
        pillars: tuple[tuple[float, float], ...] = (),
        pillar: float = 0.4,
        exit_offset: float = 0.0,
    ) -> None:
        """An open hall entered in the middle of one side; the route passes the local points
        `via` and leaves through the opposite side at `exit_offset`; square pillars at centres."""
        self._next_piece()
        self._floor(self.box(0, length, -breadth / 2, breadth / 2))
        for pa, pb in pillars:
            h = pillar / 2
            self.plan.solid.append(self.box(pa - h, pa + h, pb - h, pb + h))
        pts = [(0.0, 0.0), *via, (length, exit_offset)]
        route: list[tuple[float, float]] = []
        for (a0, b0), (a1, b1) in itertools.pairwise(pts):
            route += self._line(a0, b0, a1, b1)
        self._route(route)
        self._advance(length, exit_offset)

    def dead_end(self, side: str, *, depth: float, arm: float, margin: float = 0.8) -> None:
        """Drive into a dead end `depth` metres beyond a side arm, turn around, come back and
        take the arm (on `side` of the way in). The turtle leaves along the arm."""
        self._next_piece()
        w, sgn = self.width, 1.0 if side == "left" else -1.0
        lane = w / 4
        end = arm + depth
        self._floor(self.box(0, end, -w / 2, w / 2))
        au = end - margin - lane
        # In on the lane away from the arm, a U-turn towards the arm side, back on the near lane.
        route = self._line(0, 0, arm, -sgn * lane)
        route += self._line(arm, -sgn * lane, au, -sgn * lane)
        route += self._arc(au, 0, lane, -90.0 * sgn, 180.0 * sgn)
        r = arm / 2
        route += self._line(au, sgn * lane, arm, sgn * lane)
        # Quarter turn into the arm around (arm, sgn * (lane + r)), ending on its centreline.
        route += self._arc(arm, sgn * (lane + r), r, -90.0 * sgn, -90.0 * sgn)
        b_end = max(w / 2, lane + r)
        if b_end > lane + r:
            route += self._line(arm - r, sgn * (lane + r), arm - r, sgn * b_end)
        elif b_end > w / 2:
            self._floor(self.box(0, arm, sgn * w / 2, sgn * b_end))
        self._route(route)
        self._advance(arm / 2, sgn * b_end)
        self.heading = (self.heading + (1 if sgn > 0 else -1)) % 4
        self.width = arm

    def _segment(self, p: tuple[float, float], q: tuple[float, float]) -> None:
        self.plan.segments.append((round(p[0]), round(p[1]), round(q[0]), round(q[1])))

    def _last_length(self) -> float:
        """Length (m) of the last floor piece along the heading (features are placed in it)."""
        box, _ = next(fb for fb in reversed(self.plan.floor) if fb[1] == self.piece)
        ux, _ = self.u
        return ((box[2] - box[0]) if ux else (box[3] - box[1])) / 1000.0

    def check_scenes(self) -> None:
        """Raise unless every route point lies in the scene it was laid in and inside no other
        (a point on the border shared by two scenes may go to either)."""
        for x, y, want in self.plan.route:
            for name, (a, b, c, d), _ in self.plan.scenes:
                if name == want and not (a <= x <= c and b <= y <= d):
                    msg = f"route point ({x:.0f}, {y:.0f}) mm lies outside its scene {want!r}"
                    raise ValueError(msg)
                if name != want and a < x < c and b < y < d:
                    msg = f"route point ({x:.0f}, {y:.0f}) mm of scene {want!r} lies in {name!r}"
                    raise ValueError(msg)

    def check_separation(self, gap_mm: int = 300, *, closed: bool = True) -> None:
        """Raise if floors of pieces that do not follow each other come closer than `gap_mm`
        (on a `closed` loop the last piece follows into the first)."""
        floor = self.plan.floor
        first, last = floor[0][1], floor[-1][1]
        for i, (a, pa) in enumerate(floor):
            for b, pb in floor[i + 1 :]:
                if abs(pa - pb) <= 1 or (closed and {pa, pb} == {first, last}):
                    continue
                dx = max(a[0] - b[2], b[0] - a[2])
                dy = max(a[1] - b[3], b[1] - a[3])
                # Two pieces apart around a corner may touch at a point, never overlap.
                if max(dx, dy) < (0 if abs(pa - pb) == 2 else gap_mm):
                    msg = f"pieces {pa} and {pb} overlap or touch: {a} and {b}"
                    raise ValueError(msg)


def route_array(plan: Plan) -> npt.NDArray[np.float64]:
    return np.array([[x, y] for x, y, _ in plan.route], dtype=np.float64) / 1000.0

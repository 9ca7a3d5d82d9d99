"""Who drives: the expert (with recovery episodes) and the replay of recorded commands.

The expert plays the paper's human driver at a constant linear velocity (0.4 m/s). It sees the
true pose and map: pure pursuit on the route's centreline gives a curvature, a wall term pushes
away from walls within `wall_distance` of the robot centre, pedestrians ahead shift the target
to the side and slow it down; the angular velocity is bounded (|w| <= 1 rad/s) and rate-limited
(2 rad/s^2), so it is continuous, as a joystick is.

Recovery: time is cut into episodes of 8 to 16 s; with probability `recovery` an episode starts
with a mistake on a straight stretch of corridor: a *heading* error (turn 20 to 40 degrees
towards a wall) or a *lateral* one (drift until 0.15 to 0.3 m from a wall), stopped early when
the footprint comes within 0.2 m of a wall. The expert then corrects until it is back on the
centreline. Ticks of both phases are flagged as recovery, and `phase` tells them apart.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from studkit.sim.geometry import Rect, WallGrid, cast_rays, rect_clearance, segment_distances
from studkit.sim.pedestrians import Crowd
from studkit.sim.robot import wrap_angle
from studkit.sim.route import Route

PASS_OFFSET = 0.35
"""How far (m) the expert moves off the centreline to pass a pedestrian."""

__all__ = [
    "DriverKind",
    "Expert",
    "ExpertSettings",
    "Phase",
    "RecoverySettings",
    "World",
]


class DriverKind(enum.StrEnum):
    EXPERT = "expert"
    REPLAY = "replay"


class Phase(enum.IntEnum):
    """What the driver is doing at a tick."""

    DRIVE = 0
    PERTURB = 1
    """Making the mistake of a recovery episode."""
    CORRECT = 2
    """Recovering from it."""

    @property
    def label(self) -> str:
        return self.name.lower()


@dataclass(frozen=True)
class ExpertSettings:
    """How the expert drives."""

    speed: float = 0.4
    lookahead: float = 0.8
    max_angular: float = 1.0
    max_angular_accel: float = 2.0
    max_linear_accel: float = 0.5
    wall_distance: float = 0.4
    wall_gain: float = 1.5
    wander: float = 0.08
    """Standard deviation (m) of a slow random drift of the target across the corridor, as a
    human driver weaves; 0 drives the centreline exactly."""
    wander_s: float = 4.0
    """Time constant (s) of that drift."""

    def to_dict(self) -> dict[str, float]:
        return {
            "speed": self.speed,
            "lookahead": self.lookahead,
            "max_angular": self.max_angular,
            "max_angular_accel": self.max_angular_accel,
            "max_linear_accel": self.max_linear_accel,
            "wall_distance": self.wall_distance,
            "wall_gain": self.wall_gain,
            "wander": self.wander,
            "wander_s": self.wander_s,
        }


@dataclass(frozen=True)
class RecoverySettings:
    """How often and how badly the expert errs before recovering."""

    fraction: float = 0.2
    episode_s: tuple[float, float] = (8.0, 16.0)
    heading_deg: tuple[float, float] = (20.0, 40.0)
    lateral_clearance: tuple[float, float] = (0.15, 0.3)
    perturb_rate: float = 0.6
    stop_clearance: float = 0.15
    anticipate_s: float = 1.0
    hold_s: float = 1.0
    settle_lateral: float = 0.1
    settle_heading: float = 0.1
    timeout_s: float = 12.0
    straight_ahead: float = 7.0
    max_free_side: float = 1.6
    min_width_ahead: float = 0.9
    """Err only where the corridor ahead keeps at least this fraction of its width here."""

    def to_dict(self) -> dict[str, float | list[float]]:
        return {
            "fraction": self.fraction,
            "episode_s": list(self.episode_s),
            "heading_deg": list(self.heading_deg),
            "lateral_clearance": list(self.lateral_clearance),
            "stop_clearance": self.stop_clearance,
        }


@dataclass
class World:
    """What the expert may look at: the route, the walls near it, the pedestrians."""

    route: Route
    walls: WallGrid
    """Walls within sonar reach (for the lateral free space)."""
    close: WallGrid
    """Walls within the wall term's reach of the robot centre."""
    footprint: Rect
    crowd: Crowd | None = None


@dataclass
class _Episode:
    kind: str = ""
    side: float = 0.0
    heading: float = 0.0
    offset: float = 0.0
    ticks: int = 0
    held: int = 0
    settled: int = 0


@dataclass
class Expert:
    """The expert driver: call :meth:`reset` at each segment start, then :meth:`command`."""

    world: World
    dt: float
    rng: np.random.Generator
    settings: ExpertSettings = field(default_factory=ExpertSettings)
    recovery: RecoverySettings = field(default_factory=RecoverySettings)

    def __post_init__(self) -> None:
        self.hint: int | None = None
        self.v = 0.0
        self.w = 0.0
        self.phase = Phase.DRIVE
        self.episode = _Episode()
        self.countdown = self._episode_ticks()
        self.drift = 0.0
        self._decay = math.exp(-self.dt / self.settings.wander_s)
        self._kick = self.settings.wander * math.sqrt(1.0 - self._decay * self._decay)

    def _episode_ticks(self) -> int:
        lo, hi = self.recovery.episode_s
        return max(1, round(self.rng.uniform(lo, hi) / self.dt))

    def reset(self, x: float, y: float, theta: float) -> None:
        """A new segment starts at this pose, at rest, driving normally."""
        self.hint = self.world.route.project(x, y).index
        self.v = 0.0
        self.w = 0.0
        self.phase = Phase.DRIVE
        self.episode = _Episode()
        self.countdown = self._episode_ticks()

    # -- the control law

    def command(self, x: float, y: float, theta: float) -> tuple[float, float, Phase]:
        """(linear, angular, phase) for the robot at this pose."""
        route = self.world.route
        proj = route.project(x, y, self.hint)
        self.hint = proj.index
        heading_err = wrap_angle(theta - proj.heading)
        self._advance_episode(x, y, theta, proj.s, proj.lateral, heading_err)
        st = self.settings
        ep = self.episode
        if self._kick:
            self.drift = self.drift * self._decay + self._kick * float(self.rng.standard_normal())
        offset = ep.offset if (self.phase is Phase.PERTURB and ep.kind == "lateral") else 0.0
        offset += self.drift
        v_target = st.speed
        shift, slow = self._pedestrians(x, y, theta)
        offset += shift
        v_target *= slow
        if self.phase is Phase.PERTURB and ep.kind == "heading":
            w_target = ep.side * self.recovery.perturb_rate
        else:
            w_target = self._pursuit(x, y, theta, proj.s, offset, max(self.v, 0.1))
            if self.phase is not Phase.PERTURB:
                w_target += self._wall_term(x, y, theta)
        w_target = max(-st.max_angular, min(st.max_angular, w_target))
        dw = st.max_angular_accel * self.dt
        self.w += max(-dw, min(dw, w_target - self.w))
        dv = st.max_linear_accel * self.dt
        self.v += max(-dv, min(dv, v_target - self.v))
        return self.v, self.w, self.phase

    def _pursuit(
        self, x: float, y: float, theta: float, s: float, offset: float, v: float
    ) -> float:
        """Pure pursuit: the angular velocity to reach the route point `lookahead` ahead."""
        tx, ty, th = self.world.route.point_at(s + self.settings.lookahead)
        if offset:
            tx -= math.sin(th) * offset
            ty += math.cos(th) * offset
        c, sn = math.cos(theta), math.sin(theta)
        dx, dy = tx - x, ty - y
        lx = c * dx + sn * dy
        ly = c * dy - sn * dx
        return v * 2.0 * ly / max(lx * lx + ly * ly, 1e-6)

    def _wall_term(self, x: float, y: float, theta: float) -> float:
        """Steer away from walls closer than `wall_distance` beside or ahead of the centre."""
        walls = self.world.close.near(x, y)
        if len(walls) == 0:
            return 0.0
        d, cx, cy = segment_distances(x, y, walls)
        d0 = self.settings.wall_distance
        near = d < d0
        if not near.any():
            return 0.0
        c, s = math.cos(theta), math.sin(theta)
        dx, dy = cx[near] - x, cy[near] - y
        fwd = c * dx + s * dy
        left = c * dy - s * dx
        dn = np.maximum(d[near], 1e-6)
        weight = (d0 - dn) / d0 * (fwd > -0.1)
        return float(-self.settings.wall_gain * np.sum(weight * left / dn))

    def _pedestrians(self, x: float, y: float, theta: float) -> tuple[float, float]:
        """(lateral target shift, speed factor) to pass the pedestrians ahead."""
        crowd = self.world.crowd
        if crowd is None or len(crowd) == 0:
            return 0.0, 1.0
        c, s = math.cos(theta), math.sin(theta)
        shift, slow = 0.0, 1.0
        for (px, py), lane in zip(crowd.xy.tolist(), crowd.lane.tolist(), strict=True):
            dx, dy = px - x, py - y
            fwd = c * dx + s * dy
            left = c * dy - s * dx
            if -0.3 < fwd < 3.5 and abs(left) < 1.0:
                # Pass on the side of the route away from the pedestrian's lane.
                shift = -math.copysign(PASS_OFFSET, lane)
                if abs(left) < 0.6 and fwd > 0:
                    slow = min(slow, max(0.25, min(1.0, (fwd - 0.5) / 1.5)))
        return shift, slow

    # -- recovery episodes

    def _advance_episode(
        self, x: float, y: float, theta: float, s: float, lateral: float, heading_err: float
    ) -> None:
        rec = self.recovery
        ep = self.episode
        if self.phase is Phase.DRIVE:
            self.countdown -= 1
            if self.countdown > 0:
                return
            self.countdown = self._episode_ticks()
            if rec.fraction > 0 and self.rng.random() < rec.fraction:
                self._start_episode(x, y, theta, s, lateral)
            return
        ep.ticks += 1
        if self.phase is Phase.PERTURB:
            # The footprint swept `anticipate_s` ahead: stop erring before a wall is too close.
            fp = self.world.footprint
            reach = fp.x_max + self.v * rec.anticipate_s
            swept = Rect(fp.x_min, reach, fp.y_min, fp.y_max)
            clear = rect_clearance(x, y, theta, swept, self.world.walls.near(x, y))
            done = ep.ticks * self.dt > rec.timeout_s / 2 or clear < rec.stop_clearance
            if ep.kind == "heading":
                done = done or ep.side * heading_err >= ep.heading
            else:
                if ep.side * (lateral - ep.offset) >= -0.03:
                    ep.held += 1
                done = done or ep.held * self.dt >= rec.hold_s
            if done:
                self.phase = Phase.CORRECT
                ep.ticks = 0
            return
        settled = abs(lateral) < rec.settle_lateral and abs(heading_err) < rec.settle_heading
        ep.settled = ep.settled + 1 if settled else 0
        if ep.settled >= 10 or ep.ticks * self.dt > rec.timeout_s:
            self.phase = Phase.DRIVE
            self.episode = _Episode()

    def _free_space(self, x: float, y: float, s: float, side: float) -> tuple[float, float]:
        """Free distance beside the robot towards `side`, and the narrowest corridor width
        (left + right free distance) over the next `straight_ahead` metres of route, as a
        fraction of the width here (below 1: something narrows the way ahead)."""
        route = self.world.route
        walls = self.world.walls.near(x, y)
        ahead = np.arange(0.0, self.recovery.straight_ahead + 1e-9, 0.2)
        ox, oy, nx, ny = [x, x], [y, y], [], []
        _, _, h = route.point_at(s)
        nx += [-math.sin(h) * side, math.sin(h) * side]
        ny += [math.cos(h) * side, -math.cos(h) * side]
        for a in ahead[1:].tolist():
            px, py, ph = route.point_at(s + a)
            ox += [px, px]
            oy += [py, py]
            nx += [-math.sin(ph), math.sin(ph)]
            ny += [math.cos(ph), -math.cos(ph)]
        d = cast_rays(np.array(ox), np.array(oy), np.array(nx), np.array(ny), walls)
        widths = d[0::2] + d[1::2]
        return float(d[0]), float(widths.min() / max(widths[0], 1e-9))

    def _start_episode(self, x: float, y: float, theta: float, s: float, lateral: float) -> None:
        """Begin a mistake if the way ahead is a straight corridor with a wall to err towards."""
        rec = self.recovery
        route = self.world.route
        side = 1.0 if self.rng.random() < 0.5 else -1.0
        kind = "heading" if self.rng.random() < 0.5 else "lateral"
        magnitude = self.rng.random()
        if route.turn_between(s, s + rec.straight_ahead) > math.radians(15.0):
            return
        if self._pedestrians(x, y, theta)[0] != 0.0:
            return
        free, narrowest = self._free_space(x, y, s, side)
        if free > rec.max_free_side or narrowest < rec.min_width_ahead:
            return
        ep = _Episode(kind=kind, side=side)
        if kind == "heading":
            lo, hi = rec.heading_deg
            ep.heading = math.radians(lo + (hi - lo) * magnitude)
        else:
            lo, hi = rec.lateral_clearance
            clearance = lo + (hi - lo) * magnitude
            move = free - self.world.footprint.y_max - clearance
            if move < 0.1:
                return
            ep.offset = lateral + side * move
        self.episode = ep
        self.phase = Phase.PERTURB

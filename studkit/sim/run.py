"""The simulation loop: sense, decide, move, check for collisions, at the profile's rate.

Each tick records the sonar reading at the current pose and the driver's command for it (a
simulator's command is exactly synchronous), then moves the robot by that command for one
period. A footprint touching a wall or a pedestrian after the move is a collision: that tick is
recorded and flagged, the segment ends, and the next one starts on the route a little further
on, after a gap of `RESET_GAP_S` in time (so `convert` splits segments there, too).

Random numbers come from one seed through independent streams (sonar noise, recovery, crowd), so
turning pedestrians on does not change the noise. Same seed and options, same arrays.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from studkit.errors import UsageError
from studkit.profiles import Profile
from studkit.sim.drivers import DriverKind, Expert, ExpertSettings, Phase, RecoverySettings, World
from studkit.sim.errors import MapError, StartPoseError
from studkit.sim.geometry import F64, WallGrid, WallSet, rect_hits_circles, rect_hits_walls
from studkit.sim.maps import SimMap
from studkit.sim.pedestrians import Crowd
from studkit.sim.replay import CommandLog, read_commands
from studkit.sim.robot import P3DX, RobotModel, step, wrap_angle
from studkit.sim.route import Route
from studkit.sim.sonar import SonarArray, SonarModel

__all__ = ["RESET_GAP_S", "SimOptions", "SimRun", "simulate", "simulate_with"]

I32 = npt.NDArray[np.int32]
I8 = npt.NDArray[np.int8]
B = npt.NDArray[np.bool_]

RESET_GAP_S = 1.0
RESET_AHEAD_M = 1.0
SONAR_CELL_M = 1.0
CLOSE_CELL_M = 0.25
NOISE_BLOCK = 1024


Policy = Callable[[F64], float]
POLICY_HISTORY = 48
"""Readings a policy sees: a DST instance's length (fewer at the start of a segment)."""


@dataclass(frozen=True)
class SimOptions:
    """Everything a run depends on besides the map and the profile."""

    minutes: float | None = 10.0
    """Simulated minutes; None with `driver=replay` replays the whole file."""
    seed: int = 0
    recovery: float = 0.2
    pedestrians: int = 0
    driver: DriverKind = DriverKind.EXPERT
    replay: Path | None = None
    """Commands to replay (a simlog or a CSV of t,linear,angular) with `driver=replay`."""
    speed: float = 0.4
    sonar: SonarModel = field(default_factory=SonarModel)
    start: tuple[float, float, float] | None = None
    """Start pose (x, y, theta); default the map's RobotHome, else the route's start."""
    robot: RobotModel = P3DX
    policy: Policy | None = field(default=None, compare=False)
    """A learned driver: the segment's last POLICY_HISTORY centre-distance readings (oldest
    first, (k, n)) -> angular velocity, driven at `speed`. The expert still resets after a
    collision; the simlog header does not record it."""

    def __post_init__(self) -> None:
        if self.minutes is None:
            if self.driver is not DriverKind.REPLAY:
                msg = "--minutes is needed unless --driver replay replays a whole file"
                raise UsageError(msg)
        elif not (self.minutes > 0 and math.isfinite(self.minutes)):
            msg = f"--minutes must be a positive number, got {self.minutes}"
            raise UsageError(msg)
        if not 0.0 <= self.recovery <= 1.0:
            msg = f"--recovery is a fraction of episodes in [0, 1], got {self.recovery}"
            raise UsageError(msg)
        if self.pedestrians < 0:
            msg = f"--pedestrians must be 0 or more, got {self.pedestrians}"
            raise UsageError(msg)
        if not 0.0 < self.speed <= self.robot.max_linear:
            msg = f"--speed must be in (0, {self.robot.max_linear}] m/s, got {self.speed}"
            raise UsageError(msg)
        if self.driver is DriverKind.REPLAY and self.replay is None:
            msg = "--driver replay needs --replay FILE (a simlog or a CSV of t,linear,angular)"
            raise UsageError(msg)

    def to_dict(self) -> dict[str, object]:
        """The options as the simlog header records them."""
        return {
            "minutes": self.minutes,
            "seed": self.seed,
            "recovery": self.recovery,
            "pedestrians": self.pedestrians,
            "driver": self.driver.value,
            "replay": self.replay.name if self.replay is not None else None,
            "speed": self.speed,
            "sonar": self.sonar.to_dict(),
            "start": list(self.start) if self.start is not None else None,
            "robot": {
                "name": self.robot.name,
                "length_front": self.robot.length_front,
                "length_rear": self.robot.length_rear,
                "width": self.robot.width,
            },
        }


@dataclass(frozen=True, eq=False)
class SimRun:
    """A finished run: one row per tick (N ticks, n transducers)."""

    sim_map: SimMap
    profile: Profile
    options: SimOptions
    sonar: SonarArray
    t: F64
    """Seconds from the start; jumps by RESET_GAP_S where a segment starts after a collision."""
    transducer: F64
    """(N, n) transducer ranges (from each mount), metres."""
    linear: F64
    angular: F64
    pose: F64
    """(N, 3) x, y, theta of the robot centre in the map, metres and radians."""
    scene: I32
    """Index into `sim_map.scenes` (-1: in no scene)."""
    segment: I32
    phase: I8
    collision: B

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def ranges(self) -> F64:
        """(N, n) centre distances (paper Eq. 1), what the dataset keeps."""
        return self.sonar.centre_distances(self.transducer)

    @property
    def points(self) -> F64:
        """(N, n, 2) echo points in the robot frame, what the sonar message carries."""
        return self.sonar.points(self.transducer)

    @property
    def recovery(self) -> B:
        return np.asarray(self.phase != Phase.DRIVE, dtype=bool)

    @property
    def scene_names(self) -> list[str]:
        names = [s.name for s in self.sim_map.scenes]
        return [names[i] if i >= 0 else "" for i in self.scene.tolist()]


def _start_pose(
    sim_map: SimMap, route: Route | None, options: SimOptions
) -> tuple[float, float, float]:
    if options.start is not None:
        return options.start
    if sim_map.home is not None:
        return sim_map.home
    if route is not None:
        return route.point_at(0.0)
    msg = f"{sim_map.source}: the map has no RobotHome and no route; pass a start pose"
    raise MapError(msg)


def _check_free(
    x: float, y: float, theta: float, walls: WallSet, robot: RobotModel, where: str
) -> None:
    hits = rect_hits_walls(x, y, theta, robot.footprint, walls)
    if hits.any():
        i = int(np.flatnonzero(hits)[0])
        x1, y1 = walls.x1[i], walls.y1[i]
        x2, y2 = x1 + walls.ex[i], y1 + walls.ey[i]
        msg = (
            f"{where}: the robot's footprint at ({x:.3f}, {y:.3f}) m, heading "
            f"{math.degrees(theta):.1f} deg overlaps wall {int(walls.index[i])} "
            f"({x1:.3f} {y1:.3f} {x2:.3f} {y2:.3f}); choose a start pose in free space"
        )
        raise StartPoseError(msg)


class _Simulator:
    """State of one run; `run()` fills the arrays of a SimRun."""

    def __init__(self, sim_map: SimMap, profile: Profile, options: SimOptions) -> None:
        self.map = sim_map
        self.profile = profile
        self.options = options
        self.dt = 1.0 / profile.rate_hz
        self.sonar = SonarArray.from_profile(profile, options.sonar)
        walls = WallSet.from_segments(sim_map.walls)
        self.walls = walls
        self.robot = options.robot
        fp = self.robot.footprint
        self.sonar_grid = WallGrid(walls, SONAR_CELL_M, self.sonar.reach)
        close_reach = max(ExpertSettings().wall_distance, fp.circumradius) + 0.05
        self.close_grid = WallGrid(walls, CLOSE_CELL_M, close_reach)
        self.route = (
            Route(sim_map.route, name=sim_map.source) if sim_map.route.shape[0] >= 2 else None
        )
        seeds = np.random.SeedSequence(options.seed).spawn(3)
        self.rng_noise = np.random.default_rng(seeds[0])
        self.rng_driver = np.random.default_rng(seeds[1])
        self.rng_crowd = np.random.default_rng(seeds[2])
        self._noise_at = NOISE_BLOCK
        self._noise_buf: F64 = np.empty((0, self.sonar.n))
        self.start: tuple[float, float, float] = (0.0, 0.0, 0.0)
        """The run's start pose (where a map without a route resets the robot to)."""

    # -- pieces of a tick

    def _noise(self) -> F64 | None:
        sigma = self.options.sonar.noise_std
        if sigma <= 0:
            return None
        if self._noise_at >= NOISE_BLOCK:
            self._noise_buf = self.rng_noise.standard_normal((NOISE_BLOCK, self.sonar.n)) * sigma
            self._noise_at = 0
        row: F64 = self._noise_buf[self._noise_at]
        self._noise_at += 1
        return row

    def _collides(self, x: float, y: float, theta: float, crowd: Crowd | None) -> bool:
        fp = self.robot.footprint
        walls = self.close_grid.near(x, y)
        if len(walls) and rect_hits_walls(x, y, theta, fp, walls).any():
            return True
        if crowd is not None and len(crowd):
            people = crowd.near(x, y, fp.circumradius + crowd.radius)
            return bool(len(people)) and bool(
                rect_hits_circles(x, y, theta, fp, people, crowd.radius).any()
            )
        return False

    def _reset_pose(self, x: float, y: float) -> tuple[float, float, float]:
        """The next free route pose at least RESET_AHEAD_M beyond the robot's projection (the
        start pose on a map without a route)."""
        if self.route is None:
            return self.start
        s = self.route.project(x, y).s + RESET_AHEAD_M
        for k in range(200):
            px, py, ph = self.route.point_at(s + 0.5 * k)
            if not self._collides(px, py, ph, None):
                return px, py, ph
        msg = f"{self.map.source}: no free route pose to reset the robot to near ({x:.2f}, {y:.2f})"
        raise MapError(msg)

    # -- the loop

    def run(self) -> SimRun:
        opts = self.options
        log: CommandLog | None = None
        if opts.driver is DriverKind.REPLAY:
            assert opts.replay is not None
            log = read_commands(opts.replay)
            n_ticks = len(log)
            if opts.minutes is not None:
                n_ticks = min(n_ticks, round(opts.minutes * 60.0 * self.profile.rate_hz))
        else:
            if self.route is None:
                msg = (
                    f"{self.map.source}: the map has no route (RoutePoint objects) for the expert "
                    "to drive; use the bundled corridor map or --driver replay"
                )
                raise MapError(msg)
            assert opts.minutes is not None
            n_ticks = round(opts.minutes * 60.0 * self.profile.rate_hz)
        x, y, th = _start_pose(self.map, self.route, opts)
        if log is not None and log.pose is not None and opts.start is None:
            x, y, th = (float(v) for v in log.pose[0])
        _check_free(x, y, th, self.walls, self.robot, self.map.source)
        self.start = (x, y, th)

        n = self.sonar.n
        t_out = np.empty(n_ticks)
        r_out = np.empty((n_ticks, n))
        lin = np.empty(n_ticks)
        ang = np.empty(n_ticks)
        pose = np.empty((n_ticks, 3))
        seg = np.empty(n_ticks, dtype=np.int32)
        phase = np.zeros(n_ticks, dtype=np.int8)
        coll = np.zeros(n_ticks, dtype=bool)

        crowd = None
        if opts.pedestrians and self.route is not None:
            s0 = self.route.project(x, y).s
            crowd = Crowd.spawn(self.route, opts.pedestrians, self.rng_crowd, start_s=s0)
        expert: Expert | None = None
        if log is None:
            assert self.route is not None
            world = World(self.route, self.sonar_grid, self.close_grid, self.robot.footprint, crowd)
            recovery = RecoverySettings(fraction=opts.recovery)
            settings = ExpertSettings(speed=opts.speed)
            expert = Expert(world, self.dt, self.rng_driver, settings, recovery)
            expert.reset(x, y, th)
        sonar, dt, rate = self.sonar, self.dt, self.profile.rate_hz
        gap_ticks = round(RESET_GAP_S * rate)
        max_step = 1.5 * dt
        clock = 0
        segment = 0
        collided = False
        ped_r = crowd.radius if crowd is not None else 0.0
        ped_reach = sonar.reach + ped_r
        history: deque[F64] = deque(maxlen=POLICY_HISTORY)
        limit = ExpertSettings().max_angular
        for k in range(n_ticks):
            if log is not None:
                tk = float(log.t[k])
                if k and (collided or log.new_segment(k, max_step)):
                    segment += 1
                    if log.pose is not None:
                        x, y, th = (float(v) for v in log.pose[k])
                    else:
                        x, y, th = self._reset_pose(x, y)
            else:
                if collided:
                    x, y, th = self._reset_pose(x, y)
                    assert expert is not None
                    expert.reset(x, y, th)
                    clock += gap_ticks
                    segment += 1
                    history.clear()
                tk = clock / rate
            collided = False
            ped_xy = crowd.near(x, y, ped_reach) if crowd is not None else None
            echo = sonar.echoes(x, y, th, self.sonar_grid.near(x, y), ped_xy, ped_r)
            r_out[k] = sonar.readings(echo, self._noise())
            t_out[k] = tk
            pose[k, 0] = x
            pose[k, 1] = y
            pose[k, 2] = th
            seg[k] = segment
            if opts.policy is not None:
                history.append(sonar.centre_distances(r_out[k : k + 1])[0])
                v = opts.speed
                w = min(limit, max(-limit, float(opts.policy(np.stack(history)))))
                step_dt = dt
            elif expert is not None:
                v, w, ph = expert.command(x, y, th)
                phase[k] = ph
                step_dt = dt
            else:
                assert log is not None
                v, w = float(log.linear[k]), float(log.angular[k])
                nxt = float(log.t[k + 1]) - tk if k + 1 < len(log) else dt
                step_dt = nxt if 0 < nxt <= max_step else dt
            lin[k] = v
            ang[k] = w
            clock += 1
            if coll[k]:
                # Recorded at the colliding pose; the segment ends with this tick.
                collided = True
                continue
            x, y, th = step(x, y, th, v, w, step_dt)
            if crowd is not None:
                crowd.step(step_dt)
            if k + 1 < n_ticks and self._collides(x, y, th, crowd):
                coll[k + 1] = True
        return self._result(t_out, r_out, lin, ang, pose, seg, phase, coll)

    def _result(
        self, t: F64, r: F64, lin: F64, ang: F64, pose: F64, seg: I32, phase: I8, coll: B
    ) -> SimRun:
        pose[:, 2] = [wrap_angle(a) for a in pose[:, 2].tolist()]
        return SimRun(
            sim_map=self.map,
            profile=self.profile,
            options=self.options,
            sonar=self.sonar,
            t=t,
            transducer=r,
            linear=lin,
            angular=ang,
            pose=pose,
            scene=self.map.scene_index(pose[:, :2]),
            segment=seg,
            phase=phase,
            collision=coll,
        )


def simulate_with(sim_map: SimMap, profile: Profile, options: SimOptions) -> SimRun:
    """Run the simulator with the given options."""
    return _Simulator(sim_map, profile, options).run()


def simulate(
    sim_map: SimMap,
    profile: Profile,
    *,
    minutes: float | None = 10.0,
    seed: int = 0,
    recovery: float = 0.2,
    pedestrians: int = 0,
    driver: DriverKind | str = DriverKind.EXPERT,
    replay: Path | None = None,
    speed: float = 0.4,
    sonar: SonarModel | None = None,
    start: tuple[float, float, float] | None = None,
) -> SimRun:
    """Drive `minutes` of simulated time on the map and return every tick (see :class:`SimRun`)."""
    options = SimOptions(
        minutes=minutes,
        seed=seed,
        recovery=recovery,
        pedestrians=pedestrians,
        driver=DriverKind(driver),
        replay=replay,
        speed=speed,
        sonar=sonar or SonarModel(),
        start=start,
    )
    return simulate_with(sim_map, profile, options)

"""The simulator log: JSON Lines, a header object and one object per tick (SPEC.md section 7).

Writing: floats are printed with 6 decimals and trailing zeros dropped, keys in a fixed order,
so the same run gives the same bytes. The file is written beside its target and renamed into
place. Reading: the header is validated against `schemas/simlog.schema.json` (and its profile
against the profile schema); ticks get fast hand checks, and any bad line is refused with a
:class:`~studkit.errors.RecordingError` naming the file and the line number.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import jsonschema
import numpy as np
import numpy.typing as npt

from studkit._version import __version__
from studkit.atomic import staged
from studkit.errors import ProfileError, RecordingError
from studkit.profiles import Profile
from studkit.sim.drivers import Phase
from studkit.sim.geometry import F64
from studkit.sources.base import ScanStatus, SourceInfo, Stream

if TYPE_CHECKING:
    from studkit.sim.run import SimRun

__all__ = [
    "SIMLOG_FORMAT",
    "SIMLOG_VERSION",
    "SimRecording",
    "SimlogData",
    "read_simlog",
    "read_simlog_data",
    "read_simlog_header",
    "write_simlog",
]

SIMLOG_FORMAT = "studkit-simlog"
SIMLOG_VERSION = 1
POINT_TOLERANCE = 1e-5
"""Largest gap (m) between a tick's range and its point's distance (6-decimal rounding: 1e-6)."""
"""Largest gap (m) between a tick's range and its point's distance (6-decimal rounding: 1e-6)."""
_PHASES = {p.label: p for p in Phase}


def fnum(v: float) -> str:
    """A float as the log prints it: 6 decimals, trailing zeros dropped, no negative zero."""
    s = f"{v:.6f}".rstrip("0")
    if s.endswith("."):
        s += "0"
    return "0.0" if s == "-0.0" else s


def _array(values: list[float]) -> str:
    return "[" + ",".join(map(fnum, values)) + "]"


def simlog_header(run: SimRun) -> dict[str, Any]:
    """The header object of a run's log."""
    m = run.sim_map
    return {
        "format": SIMLOG_FORMAT,
        "version": SIMLOG_VERSION,
        "studkit_version": __version__,
        "profile": run.profile.to_dict(),
        "map": {
            "name": m.name,
            "sha256": m.sha256,
            "walls": m.n_walls,
            "scenes": [s.name for s in m.scenes],
        },
        "seed": run.options.seed,
        "rate_hz": run.profile.rate_hz,
        "ticks": len(run),
        "options": run.options.to_dict(),
    }


def _tick_lines(run: SimRun, *, points: bool) -> list[str]:
    names = run.scene_names
    ranges = run.ranges.tolist()
    pts = run.points.tolist() if points else None
    t = run.t.tolist()
    lin, ang = run.linear.tolist(), run.angular.tolist()
    pose = run.pose.tolist()
    seg, phase, coll = run.segment.tolist(), run.phase.tolist(), run.collision.tolist()
    out = []
    for k in range(len(t)):
        parts = [f'{{"t":{fnum(t[k])}', f'"ranges":{_array(ranges[k])}']
        if pts is not None:
            parts.append('"points":[' + ",".join(_array(p) for p in pts[k]) + "]")
        ph = Phase(phase[k])
        parts += [
            f'"linear":{fnum(lin[k])}',
            f'"angular":{fnum(ang[k])}',
            f'"pose":{_array(pose[k])}',
            f'"scene":{json.dumps(names[k])}',
            f'"segment":{seg[k]}',
            f'"recovery":{"true" if ph is not Phase.DRIVE else "false"}',
            f'"phase":"{ph.label}"',
            f'"collision":{"true" if coll[k] else "false"}}}',
        ]
        out.append(",".join(parts))
    return out


def write_simlog(run: SimRun, path: Path, *, points: bool = True) -> Path:
    """Write the run as a simlog at `path` (atomically: a temporary file renamed into place)."""
    header = json.dumps(simlog_header(run), separators=(",", ":"), allow_nan=False)
    text = header + "\n" + "".join(line + "\n" for line in _tick_lines(run, points=points))
    with staged(path) as tmp:
        tmp.write_bytes(text.encode("utf-8"))
    return path


# --------------------------------------------------------------------------- reading


@cache
def _header_validator() -> jsonschema.Draft202012Validator:
    text = resources.files("studkit").joinpath("schemas/simlog.schema.json").read_text("utf-8")
    schema = json.loads(text)
    schema.pop("oneOf", None)
    schema["$ref"] = "#/$defs/header"
    return jsonschema.Draft202012Validator(schema)


@dataclass(frozen=True, eq=False)
class SimlogData:
    """Everything a simlog holds, as arrays (N ticks, n sensors)."""

    header: dict[str, Any]
    profile: Profile
    """The profile the header embeds."""
    t: F64
    ranges: F64
    points: F64 | None
    linear: F64
    angular: F64
    pose: F64 | None
    scenes: tuple[str, ...]
    segment: npt.NDArray[np.int32]
    recovery: npt.NDArray[np.bool_]
    collision: npt.NDArray[np.bool_]
    phase: npt.NDArray[np.int8]
    sha256: str
    bytes: int

    def __len__(self) -> int:
        return int(self.t.shape[0])


def _finite(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


class _Lines:
    """Hand checks of tick objects; every failure is one RecordingError with the line number."""

    def __init__(self, spath: str, n: int) -> None:
        self.spath = spath
        self.n = n

    def fail(self, lineno: int, what: str) -> RecordingError:
        return RecordingError(self.spath, f"line {lineno}: {what}")

    def numbers(self, lineno: int, obj: dict[str, Any], key: str, count: int) -> list[float]:
        v = obj[key]
        if not isinstance(v, list) or len(v) != count:
            got = f"{len(v)} values" if isinstance(v, list) else type(v).__name__
            raise self.fail(lineno, f"'{key}' must hold {count} numbers, found {got}")
        for i, x in enumerate(v):
            if not _finite(x):
                raise self.fail(lineno, f"'{key}'[{i}] is {json.dumps(x)}, not a finite number")
        return v

    def scalar(self, lineno: int, obj: dict[str, Any], key: str) -> float:
        if key not in obj:
            raise self.fail(lineno, f"the tick has no '{key}'")
        v = obj[key]
        if not _finite(v):
            raise self.fail(lineno, f"'{key}' is {json.dumps(v)}, not a finite number")
        return float(v)


def _parse(line: str, lineno: int, spath: str) -> Any:
    try:
        return json.loads(line)
    except json.JSONDecodeError as err:
        msg = f"line {lineno}: not JSON ({err.msg} at column {err.colno})"
        raise RecordingError(spath, msg) from None


def _header(line: str, spath: str) -> tuple[dict[str, Any], Profile]:
    head = _parse(line, 1, spath)
    if not isinstance(head, dict) or head.get("format") != SIMLOG_FORMAT:
        fmt = head.get("format") if isinstance(head, dict) else None
        msg = f"line 1: not a studkit simlog (the header's format is {json.dumps(fmt)}, not "
        raise RecordingError(spath, msg + f"'{SIMLOG_FORMAT}')")
    if head.get("version") != SIMLOG_VERSION:
        msg = (
            f"line 1: simlog version {json.dumps(head.get('version'))} is not supported "
            f"(this studkit reads version {SIMLOG_VERSION}); upgrade studkit"
        )
        raise RecordingError(spath, msg)
    errors = sorted(_header_validator().iter_errors(head), key=lambda e: list(e.absolute_path))
    if errors:
        err = errors[0]
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        raise RecordingError(spath, f"line 1: invalid header at {where}: {err.message}")
    try:
        profile = Profile.from_dict(head["profile"], origin="header profile")
    except ProfileError as err:
        raise RecordingError(spath, f"line 1: {err}") from None
    return head, profile


def read_simlog_header(path: Path, *, display: str | None = None) -> tuple[dict[str, Any], Profile]:
    """The header of a simlog and the profile it embeds, reading only the first line."""
    spath = display or str(path)
    try:
        with path.open("rb") as fh:
            first = fh.readline()
    except FileNotFoundError:
        raise RecordingError(spath, "no such file") from None
    except OSError as err:
        raise RecordingError(spath, f"cannot read it ({err.strerror or err})") from err
    if not first.strip():
        raise RecordingError(spath, "line 1: empty; a simlog starts with its header object")
    return _header(first.decode("utf-8", errors="replace"), spath)


def read_simlog_data(path: Path, *, display: str | None = None) -> SimlogData:
    """Read and check a simlog (against the profile its own header carries)."""
    spath = display or str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise RecordingError(spath, "no such file") from None
    except OSError as err:
        raise RecordingError(spath, f"cannot read it ({err.strerror or err})") from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise RecordingError(spath, f"not UTF-8 text at byte {err.start}; not a simlog") from None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    if not lines or not lines[0].strip():
        raise RecordingError(spath, "line 1: empty; a simlog starts with its header object")
    head, profile = _header(lines[0], spath)
    n = profile.n_sensors
    chk = _Lines(spath, n)
    m = len(lines) - 1
    t = np.empty(m)
    ranges = np.empty((m, n))
    points: F64 | None = None
    lin = np.empty(m)
    ang = np.empty(m)
    pose: F64 | None = None
    scenes: list[str] = []
    seg = np.zeros(m, dtype=np.int32)
    rec = np.zeros(m, dtype=bool)
    coll = np.zeros(m, dtype=bool)
    phase = np.zeros(m, dtype=np.int8)
    prev = -math.inf
    for k in range(m):
        lineno = k + 2
        obj = _parse(lines[k + 1], lineno, spath)
        if not isinstance(obj, dict):
            raise chk.fail(lineno, f"a tick must be a JSON object, found {type(obj).__name__}")
        tk = chk.scalar(lineno, obj, "t")
        if tk < prev:
            raise chk.fail(lineno, f"time goes backwards: t={tk!r} s after t={prev!r} s")
        prev = t[k] = tk
        if "ranges" not in obj:
            raise chk.fail(lineno, "the tick has no 'ranges'")
        ranges[k] = chk.numbers(lineno, obj, "ranges", n)
        lin[k] = chk.scalar(lineno, obj, "linear")
        ang[k] = chk.scalar(lineno, obj, "angular")
        if "points" in obj:
            p = obj["points"]
            if not isinstance(p, list) or len(p) != n:
                raise chk.fail(lineno, f"'points' must hold {n} [x, y] pairs")
            if points is None:
                if k:
                    raise chk.fail(lineno, "'points' appear here but not on the ticks before")
                points = np.empty((m, n, 2))
            for i, xy in enumerate(p):
                if not (isinstance(xy, list) and len(xy) == 2 and all(map(_finite, xy))):
                    raise chk.fail(lineno, f"'points'[{i}] is {json.dumps(xy)}, not [x, y]")
            points[k] = p
        elif points is not None:
            raise chk.fail(lineno, "the tick has no 'points' though the ticks before have")
        if "pose" in obj:
            if pose is None:
                if k:
                    raise chk.fail(lineno, "'pose' appears here but not on the ticks before")
                pose = np.empty((m, 3))
            pose[k] = chk.numbers(lineno, obj, "pose", 3)
        elif pose is not None:
            raise chk.fail(lineno, "the tick has no 'pose' though the ticks before have")
        scene = obj.get("scene", "")
        if not isinstance(scene, str):
            raise chk.fail(lineno, "'scene' must be a string")
        scenes.append(scene)
        sg = obj.get("segment", 0)
        if not isinstance(sg, int) or isinstance(sg, bool) or sg < 0:
            raise chk.fail(lineno, f"'segment' is {json.dumps(sg)}, not an integer >= 0")
        seg[k] = sg
        for key, arr in (("recovery", rec), ("collision", coll)):
            flag = obj.get(key, False)
            if not isinstance(flag, bool):
                raise chk.fail(lineno, f"'{key}' is {json.dumps(flag)}, not true or false")
            arr[k] = flag
        label = obj.get("phase", "correct" if rec[k] else "drive")
        if label not in _PHASES:
            raise chk.fail(
                lineno, f"'phase' is {json.dumps(label)}, not one of drive, perturb, correct"
            )
        phase[k] = _PHASES[label]
    if m == 0:
        raise RecordingError(spath, "line 2: the simlog holds no ticks after its header")
    if points is not None:
        off = np.abs(np.hypot(points[..., 0], points[..., 1]) - ranges)
        bad = np.flatnonzero((off > POINT_TOLERANCE).any(axis=1))
        if bad.size:
            k = int(bad[0])
            i = int(np.argmax(off[k]))
            msg = (
                f"'ranges'[{i}] = {float(ranges[k, i])!r} m but its point is "
                f"{float(np.hypot(*points[k, i]))!r} m from the centre; ranges are the points' "
                "distances (paper Eq. 1)"
            )
            raise chk.fail(k + 2, msg)
    if "ticks" in head and head["ticks"] != m:
        msg = (
            f"line 1: the header promises {head['ticks']} ticks but the file holds {m} (truncated?)"
        )
        raise RecordingError(spath, msg)
    return SimlogData(
        header=head,
        profile=profile,
        t=t,
        ranges=ranges,
        points=points,
        linear=lin,
        angular=ang,
        pose=pose,
        scenes=tuple(scenes),
        segment=seg,
        recovery=rec,
        collision=coll,
        phase=phase,
        sha256=hashlib.sha256(raw).hexdigest(),
        bytes=len(raw),
    )


@dataclass(frozen=True, eq=False)
class SimRecording:
    """A simlog read as a source: the :class:`Stream` plus what only a simulator knows."""

    stream: Stream
    scenes: tuple[str, ...]
    """Scene of each scan, aligned with `stream.scan_time` ("" where in none)."""
    recovery: npt.NDArray[np.bool_]
    collision: npt.NDArray[np.bool_]
    segment: npt.NDArray[np.int32]
    pose: F64 | None
    header: dict[str, Any]


def _same_sensors(a: Profile, b: Profile) -> bool:
    if a.n_sensors != b.n_sensors:
        return False
    for s, q in zip(a.sensors, b.sensors, strict=True):
        pa = (s.x, s.y, s.heading_deg, s.range_min, s.range_max)
        pb = (q.x, q.y, q.heading_deg, q.range_min, q.range_max)
        if any(abs(u - v) > 1e-9 for u, v in zip(pa, pb, strict=True)):
            return False
    return True


def read_simlog(
    path: Path, profile: Profile, *, recording: str, display: str | None = None
) -> SimRecording:
    """Read a simlog as one recording of domain "sim" for `convert`.

    Each tick is a scan at `t` with its ranges and a command at the same `t` (sync bias 0). The
    log must have been simulated for `profile`'s sensors (same count, poses and ranges).
    """
    spath = display or str(path)
    data = read_simlog_data(path, display=spath)
    if not _same_sensors(data.profile, profile):
        msg = (
            f"line 1: simulated for profile {data.profile.name!r} ({data.profile.n_sensors} "
            f"sensors), which does not match profile {profile.name!r} ({profile.n_sensors} "
            "sensors at these poses); pass the --profile it was simulated with"
        )
        raise RecordingError(spath, msg)
    n = len(data)
    info = SourceInfo(
        recording=recording,
        file=spath,
        kind="simlog",
        sha256=data.sha256,
        bytes=data.bytes,
        messages={"ticks": n},
        time_span=(float(data.t[0]), float(data.t[-1])),
        topics={},
    )
    stream = Stream(
        info=info,
        scan_time=data.t.copy(),
        scan_status=np.full(n, ScanStatus.OK, dtype=np.int8),
        ranges=data.ranges.astype(np.float32),
        cmd_time=data.t.copy(),
        linear=data.linear.astype(np.float32),
        angular=data.angular.astype(np.float32),
        domain="sim",
        scene=np.asarray(data.scenes, dtype=np.str_),
    )
    return SimRecording(
        stream=stream,
        scenes=data.scenes,
        recovery=data.recovery,
        collision=data.collision,
        segment=data.segment,
        pose=data.pose,
        header=data.header,
    )

"""The simulator log and bags: round trip, schema, determinism, bad lines, conversion."""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import numpy.typing as npt
import pytest

from studkit.convert import ConvertOptions, convert
from studkit.errors import RecordingError
from studkit.profiles import Profile, load_profile
from studkit.samples import synchronise
from studkit.sim.bags import CMD_LATENCY_NS, write_sim_bag
from studkit.sim.maps import SimMap, load_map
from studkit.sim.run import SimRun, simulate
from studkit.sim.simlog import (
    fnum,
    read_simlog,
    read_simlog_data,
    read_simlog_header,
    write_simlog,
)
from studkit.sources.bagwriter import BagFormat
from studkit.sources.hashing import sha256_source
from studkit.sources.rosbag import read_rosbag
from studkit.splits import SplitMethod, SplitSettings


@pytest.fixture(scope="module")
def corridor() -> SimMap:
    return load_map("corridor")


@pytest.fixture(scope="module")
def short_run(corridor: SimMap) -> SimRun:
    return simulate(corridor, load_profile("p3dx"), minutes=1.5, seed=3, recovery=0.5)


@pytest.fixture(scope="module")
def log_path(short_run: SimRun, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_simlog(short_run, tmp_path_factory.mktemp("simlog") / "run.jsonl")


def as_logged(a: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """What the log keeps of each value: its 6-decimal text read back."""
    flat = [float(fnum(v)) for v in a.ravel().tolist()]
    return np.array(flat, dtype=np.float64).reshape(a.shape)


def test_round_trip(short_run: SimRun, log_path: Path, p3dx: Profile) -> None:
    data = read_simlog_data(log_path)
    assert len(data) == len(short_run)
    np.testing.assert_array_equal(data.t, as_logged(short_run.t))
    np.testing.assert_array_equal(data.ranges, as_logged(short_run.ranges))
    assert data.points is not None and data.pose is not None
    np.testing.assert_array_equal(data.points, as_logged(short_run.points))
    np.testing.assert_array_equal(data.pose, as_logged(short_run.pose))
    np.testing.assert_array_equal(data.linear, as_logged(short_run.linear))
    np.testing.assert_array_equal(data.angular, as_logged(short_run.angular))
    assert list(data.scenes) == short_run.scene_names
    np.testing.assert_array_equal(data.segment, short_run.segment)
    np.testing.assert_array_equal(data.recovery, short_run.recovery)
    np.testing.assert_array_equal(data.phase, short_run.phase)
    np.testing.assert_array_equal(data.collision, short_run.collision)
    assert data.recovery.any()
    assert data.profile == p3dx
    assert data.header["map"]["sha256"] == load_map("corridor").sha256


def test_lines_follow_the_schema(log_path: Path) -> None:
    schema = json.loads(
        resources.files("studkit").joinpath("schemas/simlog.schema.json").read_text("utf-8")
    )
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    lines = log_path.read_text("utf-8").splitlines()
    for line in lines[:50]:
        validator.validate(json.loads(line))
    head = json.loads(lines[0])
    assert head["format"] == "studkit-simlog" and head["version"] == 1
    assert head["ticks"] == len(lines) - 1
    assert head["profile"] == load_profile("p3dx").to_dict()
    assert set(json.loads(lines[1])) == {
        "t", "ranges", "points", "linear", "angular", "pose", "scene", "segment", "recovery",
        "phase", "collision",
    }  # fmt: skip


def test_header_alone(log_path: Path, p3dx: Profile) -> None:
    head, profile = read_simlog_header(log_path)
    assert profile == p3dx and head["ticks"] == len(read_simlog_data(log_path))


def test_read_as_a_stream(log_path: Path, p3dx: Profile) -> None:
    rec = read_simlog(log_path, p3dx, recording="sim/run", display="run.jsonl")
    s = rec.stream
    assert s.domain == "sim" and s.info.kind == "simlog" and s.info.file == "run.jsonl"
    assert s.info.recording == "sim/run" and s.info.messages == {"ticks": s.n_scans}
    assert s.info.sha256 == sha256_source(log_path)[0]
    np.testing.assert_array_equal(s.scan_time, s.cmd_time)
    assert (s.scan_status == 0).all() and s.ranges.dtype == np.float32
    assert len(rec.scenes) == s.n_scans and rec.recovery.any()
    sync = synchronise(s, p3dx)
    assert sync.accepted == s.n_scans
    assert (sync.samples.sync_bias == 0).all()
    # Max-range readings, printed with 6 decimals, still sit on the profile's bounds.
    assert sync.clamped_high == sync.clamped_low == 0
    assert (s.ranges == p3dx.upper_bounds).any()


def test_other_profile_is_refused(log_path: Path, p3dx: Profile) -> None:
    data = p3dx.to_dict()
    data["sensors"] = data["sensors"][:8]
    with pytest.raises(RecordingError, match="line 1: simulated for profile 'p3dx'"):
        read_simlog(log_path, Profile.from_dict(data), recording="r")


def test_same_seed_same_bytes(corridor: SimMap, p3dx: Profile, tmp_path: Path) -> None:
    def log(seed: int, name: str) -> bytes:
        run = simulate(corridor, p3dx, minutes=1.0, seed=seed, recovery=0.5, pedestrians=3)
        return write_simlog(run, tmp_path / name).read_bytes()

    a, b, c = log(7, "a.jsonl"), log(7, "b.jsonl"), log(8, "c.jsonl")
    assert a == b
    assert a != c


@pytest.mark.parametrize("fmt", list(BagFormat))
def test_bags_are_deterministic_and_convert(
    short_run: SimRun, tmp_path: Path, p3dx: Profile, fmt: BagFormat
) -> None:
    name = "sim.bag" if fmt is BagFormat.ROS1 else "sim"
    one = write_sim_bag(short_run, tmp_path / "one" / name, fmt)
    two = write_sim_bag(short_run, tmp_path / "two" / name, fmt)
    assert sha256_source(one) == sha256_source(two)
    assert sorted(p.name for p in (tmp_path / "one").iterdir()) == [name]  # nothing left over
    stream = read_rosbag(one, p3dx, recording="sim")
    assert stream.n_scans == stream.n_commands == len(short_run)
    sync = synchronise(stream, p3dx)
    assert sync.accepted == len(short_run)
    lo, hi = CMD_LATENCY_NS
    bias = sync.samples.sync_bias.astype(np.float64)
    assert bias.min() >= lo * 1e-9 - 1e-6 and bias.max() <= hi * 1e-9 + 1e-6
    # The ranges survive the float32 points of the message.
    np.testing.assert_allclose(stream.ranges, short_run.ranges, atol=2e-6)


def test_bag_converts_to_a_sim_dataset(short_run: SimRun, tmp_path: Path, p3dx: Profile) -> None:
    write_sim_bag(short_run, tmp_path / "rec" / "sim.bag", BagFormat.ROS1)
    out = tmp_path / "ds"
    result = convert(
        [tmp_path / "rec"],
        out,
        ConvertOptions(profile=p3dx, name="sim", split=SplitSettings(method=SplitMethod.RANDOM)),
    )
    # One segment (no collision): every tick is a sample, every 48 in a row an instance.
    assert not short_run.collision.any()
    assert result.meta["counts"]["accepted"] == len(short_run)
    assert result.meta["counts"]["instances"] == len(short_run) - 47


def _tick(**changes: Any) -> dict[str, Any]:
    tick: dict[str, Any] = {"t": 0.0, "ranges": [1.0] * 16, "linear": 0.4, "angular": 0.0}
    tick.update(changes)
    return tick


def _write(path: Path, header: dict[str, Any] | str, *ticks: dict[str, Any] | str) -> Path:
    lines = [h if isinstance(h, str) else json.dumps(h) for h in (header, *ticks)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _header(**changes: Any) -> dict[str, Any]:
    head: dict[str, Any] = {
        "format": "studkit-simlog",
        "version": 1,
        "profile": load_profile("p3dx").to_dict(),
        "rate_hz": 10.0,
    }
    head.update(changes)
    return head


def test_minimal_foreign_log(tmp_path: Path, p3dx: Profile) -> None:
    path = _write(tmp_path / "min.jsonl", _header(generator="other"), _tick(), _tick(t=0.1))
    rec = read_simlog(path, p3dx, recording="min")
    assert rec.stream.n_scans == 2 and rec.scenes == ("", "") and rec.pose is None


@pytest.mark.parametrize(
    ("header", "ticks", "line", "fragment"),
    [
        (_header(), [_tick(ranges=[1.0] * 15)], 2, "'ranges' must hold 16 numbers, found 15"),
        (
            _header(),
            [_tick(), '{"t": 0.1, "ranges": [NaN' + ", 1.0" * 15 + '], "linear": 0, "angular": 0}'],
            3,
            "'ranges'[0] is NaN, not a finite number",
        ),
        (_header(), [_tick(angular=math.inf)], 2, "'angular' is Infinity"),
        (_header(), [_tick(t=1.0), _tick(t=0.5)], 3, "time goes backwards"),
        (_header(version=2), [_tick()], 1, "simlog version 2 is not supported"),
        (_header(), ['{"t": 0.0, "ranges": ['], 2, "not JSON"),
        ("{not json", [_tick()], 1, "not JSON"),
        ({"format": "other"}, [_tick()], 1, "not a studkit simlog"),
        (_header(rate_hz=-1), [_tick()], 1, "invalid header at rate_hz"),
        (_header(ticks=3), [_tick()], 1, "promises 3 ticks but the file holds 1"),
        (_header(), ["[1, 2]"], 2, "a tick must be a JSON object"),
        (_header(), [_tick(recovery="yes")], 2, "'recovery' is \"yes\""),
        (_header(), [{"ranges": [1.0] * 16, "linear": 0.4, "angular": 0.0}], 2, "no 't'"),
        (_header(), [], 2, "holds no ticks"),
        (
            _header(),
            [
                _tick(points=[[1.0, 0.0]] * 16),
                _tick(t=0.1, points=[[1.0, 0.0]] * 15 + [[0.0, 1.5]]),
            ],
            3,
            "'ranges'[15] = 1.0 m but its point is 1.5 m",
        ),
    ],
)
def test_bad_lines(
    tmp_path: Path,
    p3dx: Profile,
    header: dict[str, Any] | str,
    ticks: list[dict[str, Any] | str],
    line: int,
    fragment: str,
) -> None:
    path = _write(tmp_path / "bad.jsonl", header, *ticks)
    with pytest.raises(RecordingError) as info:
        read_simlog(path, p3dx, recording="bad")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: line {line}: "), msg
    assert fragment in msg, msg

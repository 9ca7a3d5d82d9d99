"""Scans + commands -> samples (`studkit.samples`), on streams built by hand from ground truth."""

from __future__ import annotations

import numpy as np
import pytest
from groundtruth import (
    ALL_DEFECTS,
    REASONS,
    Defects,
    Expected,
    Recording,
    bounds,
    expect,
    make_recording,
)

from studkit.errors import RecordingError
from studkit.profiles import Profile
from studkit.samples import SyncMethod, match_commands, synchronise
from studkit.sources.base import ScanStatus, SourceInfo, Stream

STATUS = {"point_count": ScanStatus.POINT_COUNT, "non_finite": ScanStatus.NON_FINITE}


def stream_of(rec: Recording, exp: Expected) -> Stream:
    """The Stream a source would yield for `rec`, built from the ground truth only."""
    good = [c for c in rec.cmds if np.isfinite(c.linear) and np.isfinite(c.angular)]
    status = np.array([STATUS.get(r or "", ScanStatus.OK) for r in exp.scan_reason], np.int8)
    return Stream(
        info=SourceInfo(rec.name, f"{rec.name}.bag", "ros1", "0" * 64, 0, {}, (0.0, 0.0)),
        scan_time=np.array([ns / 10**9 for ns in exp.scan_t_ns]),
        scan_status=status,
        ranges=exp.raw_ranges.copy(),
        cmd_time=np.array([ns / 10**9 for ns in exp.good_cmd_t_ns]),
        linear=np.array([c.linear for c in good], np.float32),
        angular=np.array([c.angular for c in good], np.float32),
    )


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("sync", ["nearest", "hold"])
@pytest.mark.parametrize("stamped", [False, True])
def test_synchronise_equals_ground_truth(
    seed: int, sync: str, stamped: bool, p3dx: Profile
) -> None:
    period = 50_000_000 if sync == "hold" else 100_000_000
    rec = make_recording(
        "r", 300, seed=seed, defects=ALL_DEFECTS, stamped_cmd=stamped, cmd_period_ns=period
    )
    exp = expect(rec, sync=sync)
    res = synchronise(stream_of(rec, exp), p3dx, method=SyncMethod(sync), tolerance=0.1)
    s = res.samples
    assert res.scans_read == exp.scans_read
    assert res.accepted == len(s) == exp.accepted
    assert res.rejected == exp.rejected
    assert set(res.rejected) == set(REASONS)
    assert res.scans_read == res.accepted + sum(res.rejected.values())
    assert (res.clamped_low, res.clamped_high) == (exp.clamped_low, exp.clamped_high)
    np.testing.assert_array_equal(s.scan_index, exp.scan_index)
    np.testing.assert_allclose(s.t, exp.t, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(s.ranges, exp.ranges)
    np.testing.assert_array_equal(s.linear, exp.linear)
    np.testing.assert_array_equal(s.angular, exp.angular)
    np.testing.assert_array_max_ulp(s.sync_bias, exp.bias, maxulp=1)
    assert s.ranges.dtype == s.sync_bias.dtype == s.linear.dtype == np.float32
    if sync == "hold":
        assert (s.sync_bias >= 0).all()


def test_each_reason_counted_alone(p3dx: Profile) -> None:
    """One defect kind at a time gives exactly its planted count and nothing else."""
    plans = {
        "no_command": Defects(no_command=5),
        "point_count": Defects(point_count=4),
        "non_finite": Defects(non_finite=3),
        "duplicate_timestamp": Defects(duplicates=2),
    }
    for reason, defects in plans.items():
        rec = make_recording("one", 200, seed=7, defects=defects)
        exp = expect(rec)
        res = synchronise(stream_of(rec, exp), p3dx)
        planted = rec.planted[reason]
        assert planted > 0
        assert res.rejected == {r: planted if r == reason else 0 for r in REASONS}


def test_clamping_to_sensor_bounds(p3dx: Profile) -> None:
    lo, hi = bounds()
    np.testing.assert_array_max_ulp(p3dx.lower_bounds, lo, maxulp=1)
    np.testing.assert_array_max_ulp(p3dx.upper_bounds, hi, maxulp=1)
    assert hi[3] == pytest.approx(5.168, abs=5e-4)  # SPEC: a 5 m echo on sensor 3 reads 5.168 m
    rec = make_recording("clamp", 120, seed=8, defects=Defects(clamp_high=4, clamp_low=2))
    exp = expect(rec)
    assert (exp.clamped_high, exp.clamped_low) == (4, 2)
    res = synchronise(stream_of(rec, exp), p3dx)
    assert (res.clamped_high, res.clamped_low) == (4, 2)
    r = res.samples.ranges
    assert (r >= lo).all() and (r <= hi).all()
    assert int((r == hi).sum()) == 4 and int((r == lo).sum()) == 2


def test_tolerance_is_strict(p3dx: Profile) -> None:
    """|bias| < tolerance: a command exactly `tolerance` away does not count."""
    info = SourceInfo("t", "t.bag", "ros1", "0" * 64, 0, {}, (0.0, 0.0))
    ranges = np.full((3, 16), 2.0, np.float32)
    stream = Stream(
        info=info,
        scan_time=np.array([1.0, 2.0, 3.0]),
        scan_status=np.zeros(3, np.int8),
        ranges=ranges,
        cmd_time=np.array([0.875, 2.125, 3.0625]),
        linear=np.array([0.1, 0.2, 0.3], np.float32),
        angular=np.array([1.0, 2.0, 3.0], np.float32),
    )
    res = synchronise(stream, p3dx, tolerance=0.125)
    assert res.rejected["no_command"] == 2
    np.testing.assert_array_equal(res.samples.scan_index, [2])
    assert res.samples.sync_bias.tolist() == [-0.0625]


def test_match_commands_nearest_and_hold() -> None:
    cmd = np.array([0.5, 1.0, 1.5, 2.25])
    scans = np.array([0.0, 0.75, 1.0, 1.2, 1.875, 3.0])
    # 0.75 is a tie between 0.5 and 1.0 (takes the earlier); 1.875 a tie between 1.5 and 2.25.
    assert match_commands(scans, cmd, SyncMethod.NEAREST).tolist() == [0, 0, 1, 1, 2, 3]
    assert match_commands(scans, cmd, SyncMethod.HOLD).tolist() == [-1, 0, 1, 1, 2, 3]
    assert match_commands(scans, np.zeros(0), SyncMethod.NEAREST).tolist() == [-1] * 6


def _stream(scan_t: list[float], cmd_t: list[float]) -> Stream:
    n = len(scan_t)
    return Stream(
        info=SourceInfo("b", "b.bag", "ros1", "0" * 64, 0, {}, (0.0, 0.0)),
        scan_time=np.array(scan_t),
        scan_status=np.zeros(n, np.int8),
        ranges=np.full((n, 16), 2.0, np.float32),
        cmd_time=np.array(cmd_t),
        linear=np.zeros(len(cmd_t), np.float32),
        angular=np.zeros(len(cmd_t), np.float32),
    )


def test_time_going_backwards_is_refused(p3dx: Profile) -> None:
    with pytest.raises(RecordingError, match=r"b\.bag: time goes backwards: scan 2 "):
        synchronise(_stream([1.0, 1.1, 1.05, 1.2], [1.0]), p3dx)
    with pytest.raises(RecordingError, match="time goes backwards: command 1 "):
        synchronise(_stream([1.0], [1.0, 0.9]), p3dx)
    rec = make_recording("back", 120, seed=9, defects=Defects(backwards=True))
    with pytest.raises(RecordingError, match="--time-source log"):
        synchronise(stream_of(rec, expect(rec)), p3dx)


def test_duplicate_needs_an_identical_time(p3dx: Profile) -> None:
    res = synchronise(_stream([1.0, 1.0, 1.0, 1.125], [1.0, 1.125]), p3dx)
    assert res.rejected["duplicate_timestamp"] == 2
    np.testing.assert_array_equal(res.samples.scan_index, [0, 3])

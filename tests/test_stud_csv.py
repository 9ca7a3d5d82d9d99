"""Legacy STUD CSV import: rows rebuilt into samples and segments, instances as the test expects.

Every CSV is written by the test from known samples (tests/legacy.py); the instances expected
are computed here from those samples, the documented synthetic times and the segment break.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from groundtruth import read_rows
from legacy import (
    RATE_HZ,
    Segment,
    assert_one_line_error,
    csv_text,
    leftovers,
    make_segment,
    run,
    sample_times,
    write_csv,
)

from studkit.validate import validate_dataset


@pytest.fixture(scope="module")
def segments() -> list[Segment]:
    return [make_segment(30, seed=1), make_segment(20, seed=2)]


def _convert(csv: Path, out: Path, *args: object) -> dict[str, object]:
    result = run("convert", csv, "-o", out, *args)
    assert result.exit_code == 0, (result.output, result.exception)
    report = validate_dataset(out)
    assert report.ok, [str(f) for f in report.findings]
    meta: dict[str, object] = json.loads((out / "dataset.json").read_text("utf-8"))
    return meta


def _expected_windows(segments: list[Segment], length: int) -> tuple[list[int], list[int]]:
    """(end, segment) of every window of `length` samples inside one segment, in order."""
    ends: list[int] = []
    segs: list[int] = []
    first = 0
    for k, s in enumerate(segments):
        for end in range(first + length - 1, first + len(s)):
            ends.append(end)
            segs.append(k)
        first += len(s)
    return ends, segs


@pytest.mark.parametrize("length", [5, 12])
def test_rows_become_the_expected_instances(
    tmp_path: Path, segments: list[Segment], length: int
) -> None:
    """An L = 5 CSV with a segment break, converted into instances of 5 and of 12 samples."""
    csv = tmp_path / "legacy-5.csv"
    rows = write_csv(csv, segments, 5)
    meta = _convert(csv, tmp_path / "ds", "--instance-length", length, "--split", "random")
    samples = np.concatenate([s.samples() for s in segments])
    times = sample_times(segments)
    got = read_rows(tmp_path / "ds", length=length)
    order = got.where("legacy-5")
    ends, segs = _expected_windows(segments, length)
    assert got.end[order].tolist() == ends
    assert got.segment[order].tolist() == segs
    assert [got.instance_id[i] for i in order] == [f"legacy-5/{e}" for e in ends]
    for pos, end in zip(order.tolist(), ends, strict=True):
        window = samples[end - length + 1 : end + 1]
        np.testing.assert_array_equal(got.ranges[pos], window[:, :16])
        np.testing.assert_array_equal(got.linear[pos], window[:, 16])
        np.testing.assert_array_equal(got.angular[pos], window[:, 17])
        np.testing.assert_array_equal(got.timestamps[pos], times[end - length + 1 : end + 1])
        assert not got.sync_bias[pos].any()
    if length == 5:  # rows are instances as they are
        flat = np.stack([np.c_[got.ranges[i], got.linear[i], got.angular[i]] for i in order])
        np.testing.assert_array_equal(flat.reshape(len(order), -1), rows)
    counts = meta["counts"]
    assert isinstance(counts, dict)
    assert counts["scans_read"] == counts["accepted"] == len(samples)
    assert counts["clamped"] == {"low": 0, "high": 0}
    sources = meta["sources"]
    assert isinstance(sources, list)
    (source,) = sources
    assert source["kind"] == "stud-csv"
    assert source["messages"] == {"rows": len(rows), "samples": len(samples)}
    assert any("synthesised at 10 Hz" in n for n in source["notes"])
    assert meta["profile"]["name"] == "p3dx"  # type: ignore[index]


def test_48_sample_rows_are_one_instance_each(tmp_path: Path) -> None:
    segments = [make_segment(60, seed=3), make_segment(50, seed=4)]
    csv = tmp_path / "stud-48.csv"
    rows = write_csv(csv, segments, 48)
    _convert(csv, tmp_path / "ds", "--split", "random")
    got = read_rows(tmp_path / "ds")
    order = got.where("stud-48")
    assert got.end[order].tolist() == [*range(47, 60), *range(107, 110)]
    flat = np.stack([np.c_[got.ranges[i], got.linear[i], got.angular[i]] for i in order])
    np.testing.assert_array_equal(flat.reshape(len(order), -1), rows)
    step = np.diff(got.timestamps[order[0]])
    np.testing.assert_allclose(step, 1 / RATE_HZ)


def test_one_row_per_sample_is_one_segment(tmp_path: Path) -> None:
    """L = 1: every row continues the previous one, so the file is one segment of its rows."""
    seg = make_segment(60, seed=5)
    csv = tmp_path / "one.csv"
    write_csv(csv, [seg], 1)
    _convert(csv, tmp_path / "ds", "--instance-length", 10, "--split", "random")
    got = read_rows(tmp_path / "ds", length=10)
    assert sorted(got.end.tolist()) == list(range(9, 60))
    assert set(got.segment.tolist()) == {0}


def _bad(tmp_path: Path, name: str, text: str, *fragments: str) -> None:
    csv = tmp_path / "in" / name
    csv.parent.mkdir(parents=True, exist_ok=True)
    csv.write_text(text, "ascii")
    out = tmp_path / "out" / "ds"
    line = assert_one_line_error(run("convert", csv, "-o", out), str(csv), *fragments)
    assert not out.exists(), line
    assert leftovers(out.parent) == []


def test_bad_csv_is_refused_with_file_and_line(tmp_path: Path) -> None:
    seg = make_segment(12, seed=6)
    good = csv_text(seg.rows(2)).splitlines()
    _bad(tmp_path, "cols.csv", "1," * 18 + "1\n", "line 1", "19 columns", "multiple of 18")
    _bad(tmp_path, "empty.csv", "", "line 1", "empty file")
    _bad(tmp_path, "blank.csv", "\n".join([*good[:2], "", *good[2:]]) + "\n", "line 3", "empty")
    bad_cell = good[3].split(",")
    bad_cell[7] = "abc"
    text = "\n".join([*good[:3], ",".join(bad_cell), *good[4:]]) + "\n"
    _bad(tmp_path, "cell.csv", text, "line 4", "column 8", "'abc' is not a number")
    text = "\n".join([*good[:4], good[4] + ",1.0", *good[5:]]) + "\n"
    _bad(tmp_path, "ragged.csv", text, "line 5", "37 fields, expected 36")


def test_csv_needs_a_continuous_profile(tmp_path: Path) -> None:
    csv = tmp_path / "x.csv"
    write_csv(csv, [make_segment(10, seed=7)], 2)
    out = tmp_path / "ds"
    result = run("convert", csv, "-o", out, "--profile", "scitos-g5-24")
    assert_one_line_error(result, str(csv), "class labels")
    assert not out.exists()

"""Legacy CSV export: import then export gives the same float32 numbers in the same row order."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from legacy import (
    UCI_CLASSES,
    Segment,
    assert_one_line_error,
    leftovers,
    make_segment,
    run,
    write_csv,
    write_uci,
)


@pytest.fixture(scope="module")
def segments() -> list[Segment]:
    return [make_segment(60, seed=11), make_segment(49, seed=12), make_segment(70, seed=13)]


def _read(path: Path) -> np.ndarray[tuple[int, int], np.dtype[np.float32]]:
    """The CSV's cells as float32, parsed with Python's float (one row per line)."""
    lines = path.read_text("ascii").splitlines()
    return np.array([[float(v) for v in ln.split(",")] for ln in lines], dtype=np.float32)


def _convert(src: Path, out: Path, *args: object) -> None:
    result = run("convert", src, "-o", out, *args)
    assert result.exit_code == 0, (result.output, result.exception)


@pytest.mark.parametrize(("length", "split"), [(48, "block"), (6, "random"), (6, "block")])
def test_import_then_export_round_trips(
    tmp_path: Path, segments: list[Segment], length: int, split: str
) -> None:
    rows_in = write_csv(tmp_path / "in" / "run.csv", [make_segment(80, 10), *segments], length)
    ds = tmp_path / "ds"
    _convert(tmp_path / "in" / "run.csv", ds, "--instance-length", length, "--split", split)
    meta = json.loads((ds / "dataset.json").read_text("utf-8"))
    assert meta["counts"]["dropped_for_leakage"] == 0
    out = tmp_path / "out" / "back.csv"
    result = run("export", ds, "--format", "stud-csv", "-o", out)
    assert result.exit_code == 0, (result.output, result.exception)
    back = _read(out)
    assert back.shape == rows_in.shape
    assert back.tobytes() == rows_in.tobytes()  # float32-exact, same order
    assert leftovers(out.parent) == ["back.csv"]


def test_shorter_rows_hold_the_newest_samples(tmp_path: Path, segments: list[Segment]) -> None:
    write_csv(tmp_path / "run.csv", segments, 12)
    ds = tmp_path / "ds"
    _convert(tmp_path / "run.csv", ds, "--instance-length", 12, "--split", "random")
    out = tmp_path / "short.csv"
    assert run("export", ds, "--length", 3, "-o", out).exit_code == 0
    expected = np.concatenate(
        [s.rows(12).reshape(-1, 12, 18)[:, -3:].reshape(-1, 54) for s in segments]
    )
    np.testing.assert_array_equal(_read(out), expected)
    # the exported file is itself a legacy CSV: rows are stride-1 windows of 3
    ds3 = tmp_path / "ds3"
    _convert(out, ds3, "--instance-length", 3, "--split", "random")
    again = tmp_path / "again.csv"
    assert run("export", ds3, "-o", again).exit_code == 0
    assert again.read_bytes() == out.read_bytes()


def test_export_refusals(tmp_path: Path, segments: list[Segment]) -> None:
    write_csv(tmp_path / "run.csv", segments[:1], 8)
    ds = tmp_path / "ds"
    _convert(tmp_path / "run.csv", ds, "--instance-length", 8)
    out = tmp_path / "out" / "x.csv"
    assert_one_line_error(run("export", ds, "--length", 9, "-o", out), "--length 9", "8")
    assert_one_line_error(run("export", ds, "--length", 0, "-o", out), "--length 0")
    assert not out.parent.exists()
    out.parent.mkdir()
    out.write_text("keep")
    assert_one_line_error(run("export", ds, "-o", out), str(out), "--overwrite")
    assert out.read_text() == "keep"
    assert run("export", ds, "-o", out, "--overwrite").exit_code == 0
    assert leftovers(out.parent) == ["x.csv"]

    uci = tmp_path / "sensor_readings_2.data"
    values = np.tile(np.array([[1.0, 0.5], [0.8, 1.2]], np.float32), (40, 1))
    write_uci(uci, values, [UCI_CLASSES[k % 4] for k in range(80)])
    uds = tmp_path / "uds"
    _convert(uci, uds)
    target = tmp_path / "uci.csv"
    line = assert_one_line_error(run("export", uds, "-o", target), str(uds), "class labels")
    assert "linear and angular" in line
    assert not target.exists()

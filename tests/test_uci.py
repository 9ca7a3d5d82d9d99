"""UCI Wall-Following import: the real files reproduce their published facts; bad files refused.

The real files are read from ../shared/data/uci-wall-following/ (skipped when absent); what they
must reproduce is read from their own `Wall-following.names` (class counts, per-column minimum,
maximum and mean) and from a plain-Python parse of each file. Synthetic files written by the test
cover line endings, profile choice and bad input.
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from legacy import UCI_CLASSES, assert_one_line_error, leftovers, run, write_uci

from studkit.loader import load
from studkit.validate import validate_dataset

UCI = Path(__file__).resolve().parents[2] / "shared" / "data" / "uci-wall-following"
PUBLISHED_COUNTS = {
    "Move-Forward": 2205,
    "Sharp-Right-Turn": 2097,
    "Slight-Right-Turn": 826,
    "Slight-Left-Turn": 328,
}
VARIANTS = {24: "scitos-g5-24", 4: "scitos-g5-4", 2: "scitos-g5-2"}
needs_uci = pytest.mark.skipif(not UCI.is_dir(), reason=f"no UCI data at {UCI}")


def _names() -> str:
    return (UCI / "Wall-following.names").read_text("utf-8")


def published_columns(n: int) -> list[tuple[str, float, float, float]]:
    """(name, max, min, mean) per column of sensor_readings_{n}.data, from its .names table."""
    text = _names()
    summary = text[text.index("Summary Statistics") :]
    start = summary.index(f"File sensor_readings_{n}.data")
    section = summary[start:].split("-- File", 1)[0]
    row = re.compile(r"^\s*(US\d+|SD_\w+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)", re.M)
    return [(m[1], float(m[2]), float(m[3]), float(m[4])) for m in row.finditer(section)]


def published_counts() -> dict[str, int]:
    return {m[1]: int(m[2]) for m in re.finditer(r"-- ([\w-]+): (\d+) samples", _names())}


def parse_plain(path: Path) -> tuple[np.ndarray[Any, Any], list[str]]:
    """The file parsed with the csv module: float32 values and class names."""
    with path.open(newline="") as fh:
        records = list(csv.reader(fh))
    values = np.array([[float(v) for v in r[:-1]] for r in records], dtype=np.float32)
    return values, [r[-1] for r in records]


def read_samples(root: Path, n: int) -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    """Distinct samples (ranges, action) rebuilt from every shard's windows."""
    meta = json.loads((root / "dataset.json").read_text("utf-8"))
    length = meta["instance"]["length"]
    total = meta["counts"]["accepted"]
    ranges = np.full((total, n), np.nan, np.float32)
    action = np.full(total, -1, np.int64)
    for split in ("train", "validation", "test"):
        for shard in meta["splits"][split]["shards"]:
            t = pq.read_table(root / shard["path"])
            for end, r, a in zip(
                t.column("end").to_pylist(),
                t.column("ranges").to_pylist(),
                t.column("action").to_pylist(),
                strict=True,
            ):
                ranges[end - length + 1 : end + 1] = np.array(r, np.float32)
                action[end - length + 1 : end + 1] = a
    return ranges, action


@pytest.fixture(scope="module")
def converted(tmp_path_factory: pytest.TempPathFactory) -> dict[int, Path]:
    """Each real file converted without --profile, whole recording in train."""
    if not UCI.is_dir():
        pytest.skip(f"no UCI data at {UCI}")
    out = tmp_path_factory.mktemp("uci")
    roots = {}
    for n in VARIANTS:
        root = out / f"uci{n}"
        src = UCI / f"sensor_readings_{n}.data"
        result = run("convert", src, "-o", root, "--split", "recording", "--name", f"uci{n}")
        assert result.exit_code == 0, (result.output, result.exception)
        roots[n] = root
    return roots


@needs_uci
@pytest.mark.parametrize("n", list(VARIANTS))
def test_real_files_reproduce_published_facts(converted: dict[int, Path], n: int) -> None:
    root = converted[n]
    report = validate_dataset(root)
    assert report.ok, [str(f) for f in report.findings]
    meta = json.loads((root / "dataset.json").read_text("utf-8"))
    assert meta["profile"]["name"] == VARIANTS[n]
    assert meta["labels"] == {"kind": "classes", "classes": list(UCI_CLASSES)}
    counts = meta["counts"]
    assert counts["scans_read"] == counts["accepted"] == 5456
    assert counts["clamped"] == {"low": 0, "high": 0}
    assert counts["instances"] == 5456 - 47
    assert published_counts() == PUBLISHED_COUNTS
    assert meta["statistics"]["action"]["classes"] == PUBLISHED_COUNTS
    stats = meta["statistics"]["ranges"]
    assert stats["count"] == 5456
    columns = published_columns(n)
    assert [c[0] for c in columns] == [s["name"] for s in meta["profile"]["sensors"]]
    for k, (_, hi, lo, mean) in enumerate(columns):
        assert stats["max"][k] == float(np.float32(hi))
        assert stats["min"][k] == float(np.float32(lo))
        assert math.isclose(stats["mean"][k], mean, abs_tol=5e-6 + 1e-6)
    assert any("synthesised at 9 Hz" in note for note in meta["sources"][0]["notes"])


@needs_uci
@pytest.mark.parametrize("n", list(VARIANTS))
def test_samples_and_classes_row_by_row(converted: dict[int, Path], n: int) -> None:
    values, names = parse_plain(UCI / f"sensor_readings_{n}.data")
    ranges, action = read_samples(converted[n], n)
    np.testing.assert_array_equal(ranges, values)
    assert [UCI_CLASSES[a] for a in action.tolist()] == names


@needs_uci
@pytest.mark.parametrize("n", list(VARIANTS))
def test_views_work_with_any_sensor_count(converted: dict[int, Path], n: int) -> None:
    """2d: newest 12 samples, rows repeated ceil(66 / 12), columns ceil(200 / n), crop centred."""
    values, _ = parse_plain(UCI / f"sensor_readings_{n}.data")
    ds = load(converted[n], view="2d")
    x, y = ds.take(np.array([0, 100]))
    assert x.shape == (2, 1, 66, 200)
    ends = [int(i.split("/")[-1]) for i in ds.instance_ids[:101]]
    rep_c = math.ceil(200 / n)
    c0 = (rep_c * n - 200) // 2
    for row, end in zip((0, 1), (ends[0], ends[100]), strict=True):
        raw = values[end - 11 : end + 1]
        big = np.repeat(np.repeat(raw, 6, axis=0), rep_c, axis=1)
        np.testing.assert_array_equal(x[row, 0], big[3:69, c0 : c0 + 200])
    assert y.dtype == np.int64


ROWS = [
    ([0.5, 1.25, 2.0, 4.999], "Move-Forward"),
    ([0.4, 0.9, 1.0, 1.1], "Sharp-Right-Turn"),
    ([1.0, 0.45, 2.2, 3.0], "Slight-Right-Turn"),
    ([1.5, 1.2, 2.5, 0.6], "Slight-Left-Turn"),
]


def _synthetic(path: Path, m: int = 60, *, newline: str = "\r\n", final: bool = True) -> None:
    values = np.array([ROWS[k % 4][0] for k in range(m)], dtype=np.float32)
    write_uci(path, values, [ROWS[k % 4][1] for k in range(m)], newline=newline)
    if not final:
        path.write_bytes(path.read_bytes().removesuffix(newline.encode()))


def test_line_endings_give_the_same_shards(tmp_path: Path) -> None:
    shards = []
    for k, (nl, final) in enumerate([("\r\n", True), ("\n", True), ("\n", False)]):
        src = tmp_path / f"in{k}" / "sensor_readings_4.data"
        _synthetic(src, newline=nl, final=final)
        out = tmp_path / f"ds{k}"
        result = run("convert", src, "-o", out)
        assert result.exit_code == 0, (result.output, result.exception)
        meta = json.loads((out / "dataset.json").read_text("utf-8"))
        assert meta["profile"]["name"] == "scitos-g5-4"
        assert meta["counts"]["accepted"] == 60
        shards.append(sorted(p.read_bytes() for p in (out / "data").glob("*.parquet")))
    assert shards[0] == shards[1] == shards[2]


def _bad_uci(tmp_path: Path, name: str, lines: list[str], *fragments: str) -> None:
    src = tmp_path / "in" / name
    src.parent.mkdir(parents=True, exist_ok=True)
    src.write_text("".join(f"{ln}\r\n" for ln in lines), "ascii")
    out = tmp_path / "out" / "ds"
    assert_one_line_error(run("convert", src, "-o", out), str(src), *fragments)
    assert not out.exists()
    assert leftovers(out.parent) == []


def test_bad_uci_files_are_refused_with_file_and_line(tmp_path: Path) -> None:
    good = [",".join(f"{v:.3f}" for v in r) + f",{c}" for r, c in ROWS * 15]
    wrong = [*good[:2], "1.000,2.000,3.000,Move-Forward", *good[3:]]
    _bad_uci(tmp_path, "count_4.data", wrong, "line 3", "4 fields, expected 5")
    unknown = [good[0], good[1].replace("Sharp-Right-Turn", "Reverse"), *good[2:]]
    _bad_uci(tmp_path, "class_4.data", unknown, "line 2", "unknown class 'Reverse'")
    cell = [*good[:3], good[3].replace("1.500", "x"), *good[4:]]
    _bad_uci(tmp_path, "cell_4.data", cell, "line 4", "column 1", "'x' is not a number")
    header = ["US1,US2,US3,US4,Class", *good]
    _bad_uci(tmp_path, "header_4.data", header, "line 1", "header line")
    _bad_uci(tmp_path, "empty_4.data", [], "line 1", "empty file")
    _bad_uci(tmp_path, "seven.data", ["1,2,3,4,5,6,Move-Forward"], "line 1", "7 fields")


def test_profile_choice_refuses_mixed_inputs(tmp_path: Path) -> None:
    a = tmp_path / "a" / "sensor_readings_4.data"
    b = tmp_path / "b" / "sensor_readings_2.data"
    _synthetic(a)
    values = np.array([r[:2] for r, _ in ROWS * 15], np.float32)
    write_uci(b, values, [c for _, c in ROWS * 15])
    out = tmp_path / "ds"
    line = assert_one_line_error(run("convert", a, b, "-o", out), "different profiles")
    assert "scitos-g5-4" in line and "scitos-g5-2" in line
    result = run("convert", a, "-o", out, "--profile", "p3dx")
    assert_one_line_error(result, str(a), "continuous labels")
    assert not out.exists()


def test_validate_recordings_chooses_the_profile_as_convert_does(tmp_path: Path) -> None:
    """`studkit validate FILE.data` reads a UCI file with the scitos profile its columns need
    (60 synthetic rows: all accepted, 60 - 48 + 1 = 13 instances), as convert would."""
    src = tmp_path / "sensor_readings_4.data"
    _synthetic(src)
    result = run("validate", src, "--json")
    assert result.exit_code == 0, (result.output, result.exception)
    (entry,) = json.loads(result.output)
    assert entry["scans_read"] == 60 and entry["accepted"] == 60
    assert entry["instances"] == 60 - 48 + 1
    assert_one_line_error(run("validate", src, "--profile", "p3dx"), str(src), "class-labelled")

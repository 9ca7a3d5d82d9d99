"""`studkit.validate`: a clean dataset passes; each corruption is caught by the right check.

Each corruption test damages one thing and repairs everything else by hand (checksums, shard
sha256/bytes, rows), then asserts that exactly the intended check reports errors and names the file.
Expected instance ids and sample counts are computed in the test from the shards themselves.
"""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from dsbuild import (
    LENGTH,
    build_dataset,
    edit_samples,
    ids_with,
    read_meta,
    refresh_checksums,
    save_shard,
    shards,
    shared_samples,
    values,
    windows,
    with_values,
    write_meta,
    write_recordings,
)

from studkit.convert import ConvertResult
from studkit.splits import SplitMethod, SplitSettings
from studkit.validate import MAX_PER_CHECK, Check, Finding, Severity, validate_dataset

Array = npt.NDArray[Any]


@pytest.fixture(scope="session")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("bags")
    write_recordings(folder)
    return folder


@pytest.fixture(scope="session")
def pristine(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_dataset(
        bags, tmp_path_factory.mktemp("block") / "ds", SplitSettings(block_size=30)
    )


@pytest.fixture(scope="session")
def pristine_random(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    split = SplitSettings(method=SplitMethod.RANDOM, seed=3)
    return build_dataset(bags, tmp_path_factory.mktemp("random") / "ds", split)


@pytest.fixture
def ds(pristine: Path, tmp_path: Path) -> Path:
    """A private copy of the block-split dataset, free to corrupt."""
    return Path(shutil.copytree(pristine, tmp_path / "ds"))


def errors(root: Path) -> list[Finding]:
    return validate_dataset(root).errors


def only(root: Path, check: Check) -> list[Finding]:
    """The errors, asserting they all come from `check` (and that there is at least one)."""
    found = errors(root)
    assert found, "expected errors"
    assert {f.check for f in found} == {check}, [str(f) for f in found]
    return found


def flagged(found: list[Finding]) -> set[str]:
    """Instance ids named by per-instance findings."""
    return {m.group(1) for f in found if (m := re.match(r"instance '([^']+)'", f.message))}


def a_sample(root: Path) -> tuple[str, int]:
    """(recording, index) of a raw sample of the test split, 3 before its first window's end."""
    table = pq.read_table(root / shards(root, "test")[0])
    return table.column("recording")[0].as_py(), table.column("end")[0].as_py() - 3


def holding(root: Path, rec: str, j: int) -> set[str]:
    return ids_with(root, rec, lambda w: (w == j).any(axis=1))


def rows_per_split(root: Path) -> dict[str, int]:
    """Rows of each split, read from the Parquet footers."""
    return {
        s: sum(pq.ParquetFile(root / p).metadata.num_rows for p in shards(root, s))
        for s in ("train", "validation", "test")
    }


def test_clean_dataset_validates(pristine: Path) -> None:
    report = validate_dataset(pristine)
    assert report.ok, [str(f) for f in report.findings]
    assert report.findings == ()
    parquet = sorted(pristine.glob("data/*.parquet"))
    rows = rows_per_split(pristine)
    assert all(rows.values())
    assert report.summary.instances_per_split == rows
    assert report.summary.shards_checked == len(parquet) > 3
    others = [p for p in pristine.rglob("*") if p.is_file() and p.name != "checksums.sha256"]
    assert report.summary.bytes_hashed == sum(p.stat().st_size for p in others)
    assert report.summary.shared_samples == shared_samples(pristine) == 0
    as_json = json.loads(json.dumps(report.to_dict()))
    assert as_json["ok"] is True
    assert as_json["summary"]["instances_per_split"] == rows


@pytest.mark.skipif(shutil.which("sha256sum") is None, reason="no sha256sum")
def test_checksum_file_passes_sha256sum(pristine: Path) -> None:
    cmd = ["sha256sum", "-c", "--quiet", "checksums.sha256"]
    done = subprocess.run(cmd, cwd=pristine, check=False)
    assert done.returncode == 0


def test_converted_corpus_validates(converted: ConvertResult) -> None:
    """The shared corpus (every bag flavour, planted defects, rejected scans) converts clean."""
    report = validate_dataset(converted.path)
    assert report.ok, [str(f) for f in report.findings]
    assert report.summary.instances_per_split == rows_per_split(converted.path)


def test_not_a_folder(tmp_path: Path) -> None:
    report = validate_dataset(tmp_path / "missing")
    assert not report.ok
    assert [f.check for f in report.findings] == [Check.METADATA]


# --- files and checksums ---------------------------------------------------------------------


def test_flipped_byte_in_shard(ds: Path) -> None:
    rel = shards(ds, "train")[0]
    data = bytearray((ds / rel).read_bytes())
    data[len(data) // 2] ^= 0xFF
    (ds / rel).write_bytes(bytes(data))
    report = validate_dataset(ds)
    found = [f for f in report.errors if f.check is Check.CHECKSUM]
    assert {f.file for f in found} == {rel}
    assert len(found) == 2  # against checksums.sha256 and against dataset.json
    as_json = json.loads(json.dumps(report.to_dict()))
    assert as_json["ok"] is False
    assert found[0].to_dict() in as_json["findings"]
    assert found[0].to_dict()["check"] == "checksum" and found[0].to_dict()["file"] == rel


def test_deleted_shard(ds: Path) -> None:
    rel = shards(ds, "validation")[0]
    (ds / rel).unlink()
    found = errors(ds)
    assert {f.check for f in found} == {Check.SHARDS, Check.CHECKSUM}
    assert {f.file for f in found} == {rel}


def test_extra_unlisted_file(ds: Path) -> None:
    (ds / "notes.txt").write_text("hello\n", "utf-8")
    found = only(ds, Check.CHECKSUM)
    assert [f.file for f in found] == ["notes.txt"]


def test_malformed_checksum_line(ds: Path) -> None:
    with (ds / "checksums.sha256").open("a", encoding="utf-8") as fh:
        fh.write("not a checksum line\n")
    found = only(ds, Check.CHECKSUM)
    assert [f.file for f in found] == ["checksums.sha256"]


def test_unlisted_parquet_file(ds: Path) -> None:
    rel = "data/test-00001-of-00002.parquet"
    shutil.copy(ds / shards(ds, "test")[0], ds / rel)
    refresh_checksums(ds)
    found = only(ds, Check.SHARDS)
    assert [f.file for f in found] == [rel]


def test_misnamed_shard(ds: Path) -> None:
    old = shards(ds, "test")[0]
    new = "data/test-00001-of-00001.parquet"
    (ds / old).rename(ds / new)
    meta = read_meta(ds)
    meta["splits"]["test"]["shards"][0]["path"] = new
    write_meta(ds, meta)
    found = only(ds, Check.SHARDS)
    assert [f.file for f in found] == [new]


def test_missing_card(ds: Path) -> None:
    (ds / "README.md").unlink()
    refresh_checksums(ds)
    assert [f.file for f in only(ds, Check.LAYOUT)] == ["README.md"]


def test_empty_shard_is_valid(ds: Path) -> None:
    rel = shards(ds, "test")[0]
    save_shard(ds, rel, pq.read_table(ds / rel).slice(0, 0), fix_rows=True)
    report = validate_dataset(ds)
    assert report.ok, [str(f) for f in report.errors]
    assert report.summary.instances_per_split["test"] == 0


# --- dataset.json ------------------------------------------------------------------------------


def test_split_rows_wrong(ds: Path) -> None:
    meta = read_meta(ds)
    meta["splits"]["train"]["rows"] += 1
    write_meta(ds, meta)
    found = only(ds, Check.ROWS)
    assert [f.file for f in found] == ["dataset.json"]


def test_shard_rows_wrong(ds: Path) -> None:
    meta = read_meta(ds)
    meta["splits"]["test"]["shards"][0]["rows"] += 1
    meta["splits"]["test"]["rows"] += 1
    write_meta(ds, meta)
    found = only(ds, Check.ROWS)
    assert [f.file for f in found] == [meta["splits"]["test"]["shards"][0]["path"]]


def test_counts_wrong(ds: Path) -> None:
    meta = read_meta(ds)
    meta["counts"]["scans_read"] += 1
    meta["counts"]["instances_per_split"]["test"] += 1
    write_meta(ds, meta)
    found = only(ds, Check.COUNTS)
    # scans_read; instances_per_split.test against the rows; instances against their sum
    assert len(found) == 3
    assert {f.file for f in found} == {"dataset.json"}


def test_statistics_count_wrong(ds: Path) -> None:
    meta = read_meta(ds)
    meta["statistics"]["ranges"]["count"] += 1
    write_meta(ds, meta)
    assert len(only(ds, Check.STATISTICS)) == 1


@pytest.mark.parametrize("fmt", [{"name": "studkit-dst", "version": "2.0"}, {"name": "other"}])
def test_unknown_format_is_one_error(ds: Path, fmt: dict[str, str]) -> None:
    meta = read_meta(ds)
    meta["format"] = fmt
    (ds / "dataset.json").write_text(json.dumps(meta), "utf-8")  # checksums left stale
    report = validate_dataset(ds)
    assert [(f.check, f.severity, f.file) for f in report.findings] == [
        (Check.METADATA, Severity.ERROR, "dataset.json")
    ]


def test_schema_invalid_metadata(ds: Path) -> None:
    meta = read_meta(ds)
    del meta["studkit_version"]
    meta["name"] = "no spaces allowed"
    write_meta(ds, meta)
    found = only(ds, Check.METADATA)
    assert len(found) == 2
    assert any("studkit_version" in f.message for f in found)
    assert any(f.message.startswith("invalid against dataset.schema.json: name:") for f in found)


def test_unreadable_metadata(ds: Path) -> None:
    (ds / "dataset.json").write_text("{", "utf-8")
    found = errors(ds)
    assert {(f.check, f.file) for f in found} == {
        (Check.METADATA, "dataset.json"),
        (Check.CHECKSUM, "dataset.json"),
    }


# --- shard schema ------------------------------------------------------------------------------


def test_wrong_column_type(ds: Path) -> None:
    rel = shards(ds, "test")[0]
    table = pq.read_table(ds / rel)
    i = table.schema.get_field_index("segment")
    save_shard(ds, rel, table.set_column(i, "segment", table.column(i).cast(pa.int64())))
    found = only(ds, Check.SCHEMA)
    assert [f.file for f in found] == [rel]
    assert "segment" in found[0].message


def test_missing_column(ds: Path) -> None:
    rel = shards(ds, "validation")[0]
    save_shard(ds, rel, pq.read_table(ds / rel).drop_columns(["domain"]))
    assert [f.file for f in only(ds, Check.SCHEMA)] == [rel]


# --- per instance ------------------------------------------------------------------------------


def test_non_increasing_timestamp(ds: Path) -> None:
    rec, j = a_sample(ds)
    before = holding(ds, rec, j - 1)
    t_prev = next(
        float(values(t, "timestamps")[windows(t) == j - 1][0])
        for rel in shards(ds, "test")
        if (t := pq.read_table(ds / rel)).num_rows and (windows(t) == j - 1).any()
    )
    assert before

    def repeat_previous(idx: Array, ts: Array) -> None:
        ts[idx == j] = t_prev

    edit_samples(ds, rec, "timestamps", repeat_previous)
    found = only(ds, Check.TIMESTAMPS)
    # windows holding j-1 and j are out of order; those starting at j have a 2-period step
    assert flagged(found) == holding(ds, rec, j)


def test_gap_above_max_gap(ds: Path) -> None:
    rec, j = a_sample(ds)

    def shift(idx: Array, ts: Array) -> None:
        ts[idx >= j] += 1.0

    edit_samples(ds, rec, "timestamps", shift)
    found = only(ds, Check.TIMESTAMPS)
    spanning = ids_with(ds, rec, lambda w: (w == j).any(axis=1) & (w == j - 1).any(axis=1))
    assert flagged(found) == spanning
    assert all("above max_gap_s" in f.message for f in found)


def test_time_not_newest_timestamp(ds: Path) -> None:
    rel = shards(ds, "validation")[0]
    table = pq.read_table(ds / rel)
    time = table.column("time").to_numpy().copy()
    time[1] += 0.5
    i = table.schema.get_field_index("time")
    save_shard(ds, rel, table.set_column(i, table.schema.field(i), pa.array(time)))
    assert flagged(only(ds, Check.TIMESTAMPS)) == {table.column("instance_id")[1].as_py()}


def test_sync_bias_above_tolerance(ds: Path) -> None:
    rec, j = a_sample(ds)
    tolerance = read_meta(ds)["sync"]["tolerance_s"]

    def late(idx: Array, bias: Array) -> None:
        bias[idx == j] = -1.5 * tolerance

    edit_samples(ds, rec, "sync_bias", late)
    assert flagged(only(ds, Check.SYNC_BIAS)) == holding(ds, rec, j)


def test_nan_range(ds: Path) -> None:
    rec, j = a_sample(ds)

    def nan(idx: Array, ranges: Array) -> None:
        ranges[idx == j, 3] = np.nan

    edit_samples(ds, rec, "ranges", nan)
    found = only(ds, Check.RANGES)
    assert flagged(found) == holding(ds, rec, j)
    assert all("sensor 3" in f.message and "nan" in f.message for f in found)


def upper_bound(root: Path, sensor: int) -> float:
    """Distance from the centre of the point range_max along the sensor heading."""
    s = read_meta(root)["profile"]["sensors"][sensor]
    h = math.radians(s["heading_deg"])
    return math.hypot(s["x"] + s["range_max"] * math.cos(h), s["y"] + s["range_max"] * math.sin(h))


def test_range_at_bound_passes_above_fails(ds: Path) -> None:
    rec, j = a_sample(ds)
    bound = upper_bound(ds, 5)

    def set_to(value: float) -> Any:
        def edit(idx: Array, ranges: Array) -> None:
            ranges[idx == j, 5] = value

        return edit

    edit_samples(ds, rec, "ranges", set_to(float(np.float32(bound))))
    assert errors(ds) == []
    edit_samples(ds, rec, "ranges", set_to(bound * 1.001))
    found = only(ds, Check.RANGES)
    assert flagged(found) == holding(ds, rec, j)
    assert all("sensor 5" in f.message for f in found)


def test_nan_label(ds: Path) -> None:
    rec, j = a_sample(ds)

    def nan(idx: Array, angular: Array) -> None:
        angular[idx == j] = np.nan

    edit_samples(ds, rec, "angular", nan)
    assert flagged(only(ds, Check.LABELS)) == holding(ds, rec, j)


def test_findings_are_capped(ds: Path) -> None:
    def nan(idx: Array, ranges: Array) -> None:
        ranges[...] = np.nan

    for rec in ("rec_a", "rec_b"):
        edit_samples(ds, rec, "ranges", nan)
    found = only(ds, Check.RANGES)
    for rel in (p for s in ("train", "validation", "test") for p in shards(ds, s)):
        rows = pq.ParquetFile(ds / rel).metadata.num_rows
        mine = [f.message for f in found if f.file == rel]
        assert len(mine) == min(rows, MAX_PER_CHECK) + (rows > MAX_PER_CHECK)
        if rows > MAX_PER_CHECK:
            assert mine[-1] == f"... and {rows - MAX_PER_CHECK} more ranges findings in this file"


def test_bad_domain(ds: Path) -> None:
    rel = shards(ds, "test")[0]
    table = pq.read_table(ds / rel)
    domain = table.column("domain").to_pylist()
    domain[2] = "mars"
    i = table.schema.get_field_index("domain")
    save_shard(ds, rel, table.set_column(i, table.schema.field(i), pa.array(domain)))
    assert flagged(only(ds, Check.DOMAIN)) == {table.column("instance_id")[2].as_py()}


def test_instance_id_not_recording_end(ds: Path) -> None:
    rel = shards(ds, "test")[0]
    table = pq.read_table(ds / rel)
    ids = table.column("instance_id").to_pylist()
    ids[0] = ids[0] + "0"
    i = table.schema.get_field_index("instance_id")
    save_shard(ds, rel, table.set_column(i, table.schema.field(i), pa.array(ids)))
    assert flagged(only(ds, Check.IDS)) == {ids[0]}


def test_duplicated_instance(ds: Path) -> None:
    rel = shards(ds, "train")[1]
    table = pq.read_table(ds / rel)
    save_shard(ds, rel, pa.concat_tables([table, table.slice(5, 1)]), fix_rows=True)
    found = only(ds, Check.IDS)
    assert flagged(found) == {table.column("instance_id")[5].as_py()}
    assert [f.file for f in found] == [rel]


def test_window_disagreeing_on_a_shared_sample(ds: Path) -> None:
    rel = shards(ds, "train")[0]
    table = pq.read_table(ds / rel)
    ranges = values(table, "ranges")
    ranges[40, 6, 2] += 0.01  # one window's copy of one raw sample
    save_shard(ds, rel, with_values(table, "ranges", ranges))
    found = only(ds, Check.CONSISTENCY)
    rec, j = table.column("recording")[40].as_py(), int(windows(table)[40, 6])
    assert flagged(found) <= holding(ds, rec, j)
    assert all(f"raw sample {j} " in f.message for f in found)


# --- leakage -----------------------------------------------------------------------------------


def test_raw_sample_in_two_splits(ds: Path) -> None:
    """Move a train instance whose neighbours stay in train into the test split."""
    src = shards(ds, "train")[0]
    table = pq.read_table(ds / src)
    end, recs = table.column("end").to_numpy(), table.column("recording").to_pylist()
    row = next(
        i
        for i in range(1, table.num_rows - 1)
        if recs[i - 1] == recs[i] == recs[i + 1] and end[i - 1] + 1 == end[i] == end[i + 1] - 1
    )
    dst = shards(ds, "test")[-1]
    moved = table.slice(row, 1)
    save_shard(
        ds, src, pa.concat_tables([table.slice(0, row), table.slice(row + 1)]), fix_rows=True
    )
    save_shard(ds, dst, pa.concat_tables([pq.read_table(ds / dst), moved]), fix_rows=True)
    report = validate_dataset(ds)
    found = only(ds, Check.LEAKAGE)
    assert len(found) == 1
    assert found[0].file == dst
    assert report.summary.shared_samples == shared_samples(ds) == LENGTH


def test_random_split_only_warns(pristine_random: Path) -> None:
    report = validate_dataset(pristine_random)
    assert report.ok, [str(f) for f in report.errors]
    assert [(f.check, f.severity) for f in report.warnings] == [(Check.LEAKAGE, Severity.WARNING)]
    expected = shared_samples(pristine_random)
    assert expected > 0
    assert report.summary.shared_samples == expected
    assert str(expected) in report.warnings[0].message

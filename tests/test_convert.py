"""`studkit.convert.convert` end to end, compared with values computed by hand from ground truth.

Every expected value comes from `groundtruth.expect` / `groundtruth.block_split`, which reimplement
SPEC.md sections 2, 3 and 5 in plain Python; the written Parquet shards are read back with pyarrow.
"""

from __future__ import annotations

import errno
import hashlib
import importlib
import json
import shutil
import subprocess
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from groundtruth import (
    ALL_DEFECTS,
    CMD_TOPIC,
    CORPUS_BLOCK_SIZE,
    CORPUS_PLAN,
    P3DX_POSES_MM,
    SONAR_TOPIC,
    SPLIT_NAMES,
    TIE_OFFSET_NS,
    Corpus,
    Defects,
    Expected,
    Rows,
    assert_rows_match,
    block_split,
    expect,
    make_recording,
    read_rows,
    write_recording,
)

from studkit.convert import ConvertOptions, ConvertResult, convert
from studkit.errors import DatasetWriteError, OutputExistsError
from studkit.profiles import Profile
from studkit.recording import SampleOptions
from studkit.samples import SyncMethod
from studkit.sources.bagwriter import BagFormat
from studkit.sources.base import TimeSource
from studkit.splits import SplitMethod, SplitSettings

NAMES = [plan[0] for plan in CORPUS_PLAN]
EPOCH = "1700000000"


def _json(path: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(path.read_text("utf-8"))
    return data


def _source(report: dict[str, Any], name: str) -> dict[str, Any]:
    found: list[dict[str, Any]] = [s for s in report["sources"] if s.get("recording") == name]
    assert len(found) == 1, name
    return found[0]


def _tree(root: Path) -> dict[str, bytes]:
    """Every file under root, by relative path."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def expected(corpus: Corpus) -> dict[str, Expected]:
    return corpus.expected()


@pytest.fixture(scope="module")
def rows(converted: ConvertResult) -> Rows:
    return read_rows(converted.path)


@pytest.fixture(scope="module")
def all_rows(corpus: Corpus, p3dx: Profile, tmp_path_factory: pytest.TempPathFactory) -> Rows:
    """The corpus converted with ratios 1/0/0: every instance is written, none dropped."""
    out = tmp_path_factory.mktemp("all") / "ds"
    opts = ConvertOptions(profile=p3dx, split=SplitSettings(ratios=(1.0, 0.0, 0.0)))
    return read_rows(convert([corpus.root], out, opts).path)


@pytest.fixture(scope="module")
def report(converted: ConvertResult) -> dict[str, Any]:
    return _json(converted.path / "report.json")


# ---------------------------------------------------------------- values


@pytest.mark.parametrize("name", NAMES)
def test_instances_equal_ground_truth(
    name: str, rows: Rows, all_rows: Rows, expected: dict[str, Expected]
) -> None:
    assert len(assert_rows_match(rows, expected[name])) > 0
    assert len(assert_rows_match(all_rows, expected[name])) == len(expected[name].ends) > 100
    assert set(all_rows.split) == {"train"}


@pytest.mark.parametrize("name", NAMES)
def test_tie_takes_the_earlier_command(name: str, corpus: Corpus, all_rows: Rows) -> None:
    rec = corpus.items[name].rec
    exp = expect(rec)
    assert len(rec.tie_scans) == 3
    for scan in rec.tie_scans:
        k = exp.scan_index.index(scan)
        assert exp.bias_ns[k] == TIE_OFFSET_NS
        # The sample's value in some written window: +1/32 s, and the earlier command's angular.
        rows = all_rows
        pos = rows.where(name)
        col = k - (rows.end[pos] - 47)
        hit = np.flatnonzero((col >= 0) & (col < 48))
        assert hit.size, "the tie sample is in no written instance"
        r, c = pos[hit[0]], col[hit[0]]
        assert rows.sync_bias[r, c] == np.float32(0.03125)
        t_earlier = rec.scans[scan].stamp_ns - TIE_OFFSET_NS
        earlier, later = (
            cmd
            for cmd in rec.cmds
            if abs((cmd.stamp_ns if rec.stamped_cmd else cmd.log_ns) - t_earlier)
            in (0, 2 * TIE_OFFSET_NS)
        )
        assert rows.angular[r, c] == np.float32(earlier.angular) != np.float32(later.angular)
        assert rows.linear[r, c] == np.float32(earlier.linear)


# ---------------------------------------------------------------- accounting


@pytest.mark.parametrize("name", NAMES)
def test_report_accounts_for_every_scan(
    name: str, report: dict[str, Any], expected: dict[str, Expected], corpus: Corpus
) -> None:
    src, exp = _source(report, name), expected[name]
    assert src["status"] == "converted"
    assert src["kind"] == corpus.items[name].kind
    assert src["scans_read"] == exp.scans_read == len(corpus.items[name].rec.scans)
    assert src["accepted"] == exp.accepted
    assert src["rejected"] == exp.rejected
    assert src["scans_read"] == src["accepted"] + sum(src["rejected"].values())
    assert src["clamped"] == {"low": exp.clamped_low, "high": exp.clamped_high}
    assert src["header_stamp_fallbacks"] == exp.header_fallbacks
    assert src["commands_read"] == exp.commands_read
    assert src["commands_rejected"] == exp.commands_rejected
    assert src["segments"] == exp.n_segments
    assert src["instances"] == len(exp.ends)


@pytest.mark.parametrize("name", NAMES)
def test_planted_defects_have_exact_counts(
    name: str, report: dict[str, Any], corpus: Corpus
) -> None:
    """What was planted is what is counted: 7 scans without a command, 3 wrong point counts, ..."""
    src = _source(report, name)
    planted = corpus.items[name].rec.planted
    want = {
        "duplicate_timestamp": ALL_DEFECTS.duplicates,
        "malformed": 0,
        "no_command": ALL_DEFECTS.no_command,
        "non_finite": ALL_DEFECTS.non_finite,
        "point_count": ALL_DEFECTS.point_count,
    }
    assert src["rejected"] == want
    assert {k: planted[k] for k in want if k != "malformed"} == {
        k: v for k, v in want.items() if k != "malformed"
    }
    assert src["clamped"] == {"low": ALL_DEFECTS.clamp_low, "high": ALL_DEFECTS.clamp_high}
    assert src["header_stamp_fallbacks"] == ALL_DEFECTS.zero_stamps
    assert src["commands_rejected"] == ALL_DEFECTS.bad_cmds
    # Breaks: the no-command stretch (1), each other rejected scan (3 + 4 + 2), the pause (1).
    assert src["segments"] == 1 + 1 + 3 + 4 + 2 + 1


@pytest.mark.parametrize("name", NAMES)
def test_sync_bias_summary(
    name: str, report: dict[str, Any], expected: dict[str, Expected]
) -> None:
    summary = _source(report, name)["sync_bias"]
    b = expected[name].bias.astype(np.float64)
    assert summary["count"] == b.size
    assert summary["min"] == pytest.approx(b.min(), abs=1e-8)
    assert summary["median"] == pytest.approx(np.median(b), abs=1e-8)
    assert summary["p95_abs"] == pytest.approx(np.percentile(np.abs(b), 95), abs=1e-8)
    assert summary["max"] == pytest.approx(b.max(), abs=1e-8)
    assert summary["min"] < 0 < summary["max"]
    hist = summary["histogram"]
    assert sum(hist["counts"]) == b.size
    edges = np.linspace(-0.1, 0.1, len(hist["counts"]) + 1)
    np.testing.assert_allclose(hist["edges"], edges, atol=1e-9)
    assert hist["counts"] == np.histogram(b, bins=edges)[0].tolist()


def test_dataset_counts(converted: ConvertResult, expected: dict[str, Expected]) -> None:
    counts = converted.meta["counts"]
    assert counts == _json(converted.path / "report.json")["counts"]
    assert counts["scans_read"] == sum(e.scans_read for e in expected.values())
    assert counts["accepted"] == sum(e.accepted for e in expected.values())
    rejected: Counter[str] = Counter()
    for e in expected.values():
        rejected.update(e.rejected)
    assert counts["rejected"] == dict(rejected)
    assert counts["scans_read"] == counts["accepted"] + sum(counts["rejected"].values())
    assert counts["clamped"] == {
        "low": sum(e.clamped_low for e in expected.values()),
        "high": sum(e.clamped_high for e in expected.values()),
    }
    splits: Counter[str | None] = Counter()
    for e in expected.values():
        splits.update(block_split(e, seed=0, block_size=CORPUS_BLOCK_SIZE).values())
    assert counts["instances_per_split"] == {s: splits[s] for s in SPLIT_NAMES}
    assert counts["dropped_for_leakage"] == splits[None] > 0
    assert counts["instances"] == sum(splits[s] for s in SPLIT_NAMES)
    for s in SPLIT_NAMES:
        assert converted.meta["splits"][s]["rows"] == splits[s]


# ---------------------------------------------------------------- block split


def test_block_split_follows_spec(rows: Rows, expected: dict[str, Expected]) -> None:
    got = {(r, int(e)): s for r, e, s in zip(rows.recording, rows.end, rows.split, strict=True)}
    want: dict[tuple[str, int], str] = {}
    for name, e in expected.items():
        for end, split in block_split(e, seed=0, block_size=CORPUS_BLOCK_SIZE).items():
            if split is not None:
                want[(name, end)] = split
    assert got == want


def test_all_three_splits_have_instances(rows: Rows) -> None:
    assert set(Counter(rows.split)) == set(SPLIT_NAMES)


def test_no_raw_sample_in_two_splits(rows: Rows) -> None:
    owner: dict[tuple[str, int], str] = {}
    for rec, end, split in zip(rows.recording, rows.end.tolist(), rows.split, strict=True):
        for k in range(end - 47, end + 1):
            assert owner.setdefault((rec, k), split) == split, (rec, k)


def test_block_split_seed_changes_assignment(
    corpus: Corpus, p3dx: Profile, expected: dict[str, Expected], tmp_path: Path
) -> None:
    names = ["ros1_pc", "mcap_pc", "sqlite_pc"]
    options = ConvertOptions(
        profile=p3dx, split=SplitSettings(seed=3, block_size=CORPUS_BLOCK_SIZE)
    )
    res = convert([corpus.items[n].path for n in names], tmp_path / "ds", options)
    rows = read_rows(res.path)
    got = {(r, int(e)): s for r, e, s in zip(rows.recording, rows.end, rows.split, strict=True)}
    want = {
        (n, end): s
        for n in names
        for end, s in block_split(expected[n], seed=3, block_size=CORPUS_BLOCK_SIZE).items()
        if s is not None
    }
    assert got == want
    seed0 = {
        (n, end): s
        for n in names
        for end, s in block_split(expected[n], seed=0, block_size=CORPUS_BLOCK_SIZE).items()
    }
    assert seed0 != {
        (n, end): s
        for n in names
        for end, s in block_split(expected[n], seed=3, block_size=CORPUS_BLOCK_SIZE).items()
    }


# ---------------------------------------------------------------- provenance and settings


@pytest.mark.parametrize("name", NAMES)
def test_source_provenance(name: str, converted: ConvertResult, corpus: Corpus) -> None:
    item = corpus.items[name]
    src = next(s for s in converted.meta["sources"] if s["recording"] == name)
    assert src["file"] == str(item.path)
    assert src["kind"] == item.kind
    if item.path.is_file():
        assert src["sha256"] == hashlib.sha256(item.path.read_bytes()).hexdigest()
        assert src["bytes"] == item.path.stat().st_size
    else:
        assert len(src["sha256"]) == 64
        assert src["bytes"] == sum(p.stat().st_size for p in item.path.iterdir())
    assert src["messages"] == {SONAR_TOPIC: len(item.rec.scans), CMD_TOPIC: len(item.rec.cmds)}
    sonar = "sensor_msgs/msg/PointCloud2" if item.pointcloud2 else "sensor_msgs/msg/PointCloud"
    cmd = "geometry_msgs/msg/TwistStamped" if item.rec.stamped_cmd else "geometry_msgs/msg/Twist"
    assert src["topics"] == {SONAR_TOPIC: sonar, CMD_TOPIC: cmd}
    logs = [s.log_ns for s in item.rec.scans] + [c.log_ns for c in item.rec.cmds]
    assert src["time_span"][0] == pytest.approx(min(logs) / 1e9, abs=2e-9)
    assert src["time_span"][1] == pytest.approx(max(logs) / 1e9, abs=2e-9)


def test_metadata_records_settings_and_profile(converted: ConvertResult) -> None:
    meta = converted.meta
    assert meta["format"]["name"] == "studkit-dst"
    assert meta["created"] == "2023-11-14T22:13:20Z"  # SOURCE_DATE_EPOCH=1700000000
    assert meta["instance"] == {"length": 48, "stride": 1}
    assert meta["sync"] == {
        "method": "nearest",
        "tolerance_s": 0.1,
        "time_source": "header",
        "max_gap_s": pytest.approx(0.15),
    }
    assert meta["split"]["method"] == "block"
    assert meta["split"]["seed"] == 0
    assert meta["split"]["block_size"] == CORPUS_BLOCK_SIZE
    assert meta["split"]["ratios"] == {"train": 0.8, "validation": 0.1, "test": 0.1}
    sensors = meta["profile"]["sensors"]
    assert [(s["x"], s["y"], s["heading_deg"]) for s in sensors] == [
        pytest.approx((x / 1000, y / 1000, h)) for x, y, h in P3DX_POSES_MM
    ]
    assert meta["fields"]["ranges"]["shape"] == [48, 16]
    assert meta["domain"] == ["real"]


# ---------------------------------------------------------------- other sample options


@pytest.fixture(scope="module")
def hold_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    """Commands at 20 Hz, so `hold` (latest at or before) keeps most scans."""
    rec = make_recording("hold", 400, seed=11, defects=ALL_DEFECTS, cmd_period_ns=50_000_000)
    path = write_recording(rec, tmp_path_factory.mktemp("hold") / "hold.bag", BagFormat.ROS1)
    return path, rec


def _convert_one(
    path: Path, out: Path, profile: Profile, samples: SampleOptions, **kw: Any
) -> tuple[Rows, dict[str, Any]]:
    split = kw.pop("split", SplitSettings(ratios=(1.0, 0.0, 0.0)))
    res = convert([path], out, ConvertOptions(profile=profile, samples=samples, split=split, **kw))
    return read_rows(res.path, length=samples.length), _json(res.path / "report.json")


def _check_source(src: dict[str, Any], exp: Expected) -> None:
    assert src["scans_read"] == exp.scans_read
    assert src["accepted"] == exp.accepted
    assert src["rejected"] == exp.rejected
    assert src["header_stamp_fallbacks"] == exp.header_fallbacks
    assert src["segments"] == exp.n_segments
    assert src["instances"] == len(exp.ends)


def test_sync_hold(hold_bag: tuple[Path, Any], p3dx: Profile, tmp_path: Path) -> None:
    path, rec = hold_bag
    exp = expect(rec, sync="hold")
    nearest = expect(rec)
    assert exp.bias_ns != nearest.bias_ns[: len(exp.bias_ns)]
    assert min(exp.bias_ns) >= 0
    rows, report = _convert_one(path, tmp_path / "ds", p3dx, SampleOptions(sync=SyncMethod.HOLD))
    _check_source(report["sources"][0], exp)
    ends = assert_rows_match(rows, exp)
    assert len(ends) == len(exp.ends)  # ratios 1/0/0: nothing dropped
    assert (rows.sync_bias >= 0).all()


def test_time_source_log(corpus: Corpus, p3dx: Profile, tmp_path: Path) -> None:
    item = corpus.items["ros1_stamped"]
    exp = expect(item.rec, time_source="log")
    assert exp.header_fallbacks == 0
    assert exp.rejected["duplicate_timestamp"] == 0  # duplicated stamps, distinct log times
    samples = SampleOptions(time_source=TimeSource.LOG)
    rows, report = _convert_one(item.path, tmp_path / "ds", p3dx, samples)
    _check_source(report["sources"][0], exp)
    assert len(assert_rows_match(rows, exp)) == len(exp.ends)


def test_length_and_stride(corpus: Corpus, p3dx: Profile, tmp_path: Path) -> None:
    item = corpus.items["mcap_pc"]
    exp = expect(item.rec, length=20, stride=3)
    sizes = Counter(exp.segment).values()
    assert len(exp.ends) == sum((m - 20) // 3 + 1 for m in sizes if m >= 20)
    rows, report = _convert_one(
        item.path, tmp_path / "ds", p3dx, SampleOptions(length=20, stride=3)
    )
    _check_source(report["sources"][0], exp)
    assert len(assert_rows_match(rows, exp, length=20)) == len(exp.ends)


def test_max_gap_keeps_the_pause_inside_a_segment(
    corpus: Corpus, p3dx: Profile, tmp_path: Path
) -> None:
    item = corpus.items["sqlite_pc"]
    exp = expect(item.rec, max_gap=2.0)
    assert exp.n_segments == expect(item.rec).n_segments - 1
    rows, report = _convert_one(item.path, tmp_path / "ds", p3dx, SampleOptions(max_gap=2.0))
    _check_source(report["sources"][0], exp)
    assert len(assert_rows_match(rows, exp)) == len(exp.ends)


def test_tolerance(corpus: Corpus, p3dx: Profile, tmp_path: Path) -> None:
    item = corpus.items["ros1_pc"]
    exp = expect(item.rec, tolerance=0.045)
    assert exp.rejected["no_command"] > ALL_DEFECTS.no_command
    rows, report = _convert_one(item.path, tmp_path / "ds", p3dx, SampleOptions(tolerance=0.045))
    _check_source(report["sources"][0], exp)
    assert len(assert_rows_match(rows, exp)) == len(exp.ends)
    assert np.abs(rows.sync_bias).max() < 0.045


# ---------------------------------------------------------------- recording and random splits


@pytest.fixture(scope="module")
def clean_bags(tmp_path_factory: pytest.TempPathFactory) -> list[tuple[Path, Expected]]:
    """Five short recordings without defects: 120 scans, 73 instances each."""
    root = tmp_path_factory.mktemp("clean")
    out = []
    for i in range(5):
        rec = make_recording(f"clean{i}", 120, seed=20 + i, defects=Defects())
        out.append((write_recording(rec, root / f"clean{i}.bag", BagFormat.ROS1), expect(rec)))
    return out


def _splits_of(rows: Rows) -> dict[tuple[str, int], str]:
    return {(r, int(e)): s for r, e, s in zip(rows.recording, rows.end, rows.split, strict=True)}


def test_recording_split(
    clean_bags: list[tuple[Path, Expected]], p3dx: Profile, tmp_path: Path
) -> None:
    ratios = (0.6, 0.2, 0.2)
    paths = [p for p, _ in clean_bags]
    seen = []
    for seed in range(4):
        split = SplitSettings(method=SplitMethod.RECORDING, seed=seed, ratios=ratios)
        res = convert(paths, tmp_path / f"s{seed}", ConvertOptions(profile=p3dx, split=split))
        rows = read_rows(res.path)
        by_rec: dict[str, set[str]] = {}
        for r, s in zip(rows.recording, rows.split, strict=True):
            by_rec.setdefault(r, set()).add(s)
        assert all(len(v) == 1 for v in by_rec.values()), by_rec
        assert len(by_rec) == 5
        per_split = Counter(next(iter(v)) for v in by_rec.values())
        assert per_split == {"train": 3, "validation": 1, "test": 1}
        for _, exp in clean_bags:  # whole recordings: every instance, nothing dropped
            assert_rows_match(rows, exp)
            assert len(rows.where(exp.recording)) == len(exp.ends) == 73
        assert res.meta["counts"]["dropped_for_leakage"] == 0
        seen.append(tuple(sorted((r, next(iter(v))) for r, v in by_rec.items())))
    again = convert(
        paths,
        tmp_path / "again",
        ConvertOptions(profile=p3dx, split=SplitSettings(SplitMethod.RECORDING, 0, ratios)),
    )
    assert _tree(again.path / "data") == _tree(tmp_path / "s0" / "data")
    assert len(set(seen)) > 1, "four seeds gave the same recording assignment"


def test_random_split(
    clean_bags: list[tuple[Path, Expected]], p3dx: Profile, tmp_path: Path
) -> None:
    paths = [p for p, _ in clean_bags]
    total = 5 * 73
    assignments: list[dict[tuple[str, int], str]] = []
    for seed in (0, 0, 1):
        split = SplitSettings(method=SplitMethod.RANDOM, seed=seed)
        out = tmp_path / f"r{len(assignments)}"
        res = convert(paths, out, ConvertOptions(profile=p3dx, split=split))
        rows = read_rows(res.path)
        for _, exp in clean_bags:
            assert_rows_match(rows, exp)
        got = _splits_of(rows)
        assert len(got) == len(rows) == total  # every instance exactly once, none dropped
        per = Counter(got.values())
        for s, r in zip(SPLIT_NAMES, (0.8, 0.1, 0.1), strict=True):
            assert abs(per[s] - r * total) <= 1, per
        assert res.meta["split"]["leaks_between_splits"] is True
        assignments.append(got)
    assert assignments[0] == assignments[1]
    assert assignments[0] != assignments[2]


# ---------------------------------------------------------------- determinism


def _subset(corpus: Corpus) -> list[Path]:
    return [corpus.items[n].path for n in ("ros1_pc", "bare_mcap", "sqlite_cloud2", "mcap_stamped")]


def test_byte_identical_twice_and_with_jobs(
    corpus: Corpus, p3dx: Profile, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)
    split = SplitSettings(block_size=CORPUS_BLOCK_SIZE)
    trees = []
    for i, jobs in enumerate((1, 1, 2)):
        opts = ConvertOptions(profile=p3dx, split=split, jobs=jobs, max_shard_rows=150)
        res = convert(_subset(corpus), tmp_path / f"d{i}", opts)
        trees.append(_tree(res.path))
    assert any(k.startswith("data/train-00001-of-") for k in trees[0]), sorted(trees[0])
    assert trees[0] == trees[1]
    assert trees[0] == trees[2]
    listed = {line.split("  ", 1)[1] for line in trees[0]["checksums.sha256"].decode().splitlines()}
    assert listed == set(trees[0]) - {"checksums.sha256"}


@pytest.mark.skipif(shutil.which("sha256sum") is None, reason="no sha256sum binary")
def test_sha256sum_check_passes(converted: ConvertResult) -> None:
    done = subprocess.run(
        ["sha256sum", "-c", "--strict", "checksums.sha256"],
        cwd=converted.path,
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count(": OK") == len(_tree(converted.path)) - 1


# ---------------------------------------------------------------- output rules


def test_default_output_under_studkit_home(
    studkit_home: Path, corpus: Corpus, p3dx: Profile
) -> None:
    opts = ConvertOptions(profile=p3dx, name="mystud", version="2.1.0")
    res = convert([corpus.items["ros1_pc"].path], None, opts)
    target = studkit_home / "datasets" / "mystud" / "2.1.0"
    assert res.path == target
    assert (target / "dataset.json").is_file()
    meta = _json(target / "dataset.json")
    assert (meta["name"], meta["version"]) == ("mystud", "2.1.0")
    assert sorted(p.name for p in target.parent.iterdir()) == ["2.1.0"]


def test_existing_version_refused_then_replaced_with_overwrite(
    studkit_home: Path, corpus: Corpus, p3dx: Profile
) -> None:
    bag = [corpus.items["ros1_pc"].path]
    convert(bag, None, ConvertOptions(profile=p3dx))
    target = studkit_home / "datasets" / "stud" / "1.0.0"
    before = _tree(target)
    stats = {p: p.stat().st_mtime_ns for p in target.rglob("*")}
    with pytest.raises(OutputExistsError, match="--overwrite"):
        convert(bag, None, ConvertOptions(profile=p3dx, split=SplitSettings(seed=5)))
    assert _tree(target) == before
    assert {p: p.stat().st_mtime_ns for p in target.rglob("*")} == stats
    convert(bag, None, ConvertOptions(profile=p3dx, split=SplitSettings(seed=5), overwrite=True))
    assert _json(target / "dataset.json")["split"]["seed"] == 5
    assert sorted(p.name for p in target.parent.iterdir()) == ["1.0.0"]


def test_failed_write_leaves_nothing(
    tmp_path: Path, corpus: Corpus, p3dx: Profile, monkeypatch: pytest.MonkeyPatch
) -> None:
    conv = importlib.import_module("studkit.convert")  # the package exports a `convert` function

    def disk_full(root: Path) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(conv, "write_checksums", disk_full)
    bag = [corpus.items["ros1_pc"].path]
    target = tmp_path / "out" / "ds"
    with pytest.raises(DatasetWriteError, match="No space left"):
        convert(bag, target, ConvertOptions(profile=p3dx))
    assert list((tmp_path / "out").iterdir()) == []
    # An existing version survives a failed --overwrite untouched.
    monkeypatch.undo()
    convert(bag, target, ConvertOptions(profile=p3dx))
    before = _tree(target)
    monkeypatch.setattr(conv, "write_checksums", disk_full)
    with pytest.raises(DatasetWriteError):
        convert(
            bag, target, ConvertOptions(profile=p3dx, overwrite=True, split=SplitSettings(seed=9))
        )
    assert _tree(target) == before
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["ds"]

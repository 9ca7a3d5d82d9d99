"""`studkit compare`: every number checked against the ground truth of the datasets' samples."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from groundtruth import bounds
from legacy import UCI_CLASSES, Segment, make_segment, run, write_csv, write_uci

LENGTH = 8


@pytest.fixture(scope="module")
def segments() -> list[Segment]:
    return [make_segment(120, seed=21, saturate_every=7), make_segment(80, seed=22)]


@pytest.fixture(scope="module")
def datasets(tmp_path_factory: pytest.TempPathFactory, segments: list[Segment]) -> dict[str, Path]:
    """The same CSV with the paper's random split and with block split, and a UCI-style file."""
    root = tmp_path_factory.mktemp("compare")
    write_csv(root / "in" / "walk.csv", segments, LENGTH)
    out: dict[str, Path] = {}
    for split in ("random", "block"):
        out[split] = root / split
        args = ["--instance-length", LENGTH, "--split", split, "--block-size", 40]
        result = run("convert", root / "in" / "walk.csv", "-o", out[split], "--name", split, *args)
        assert result.exit_code == 0, (result.output, result.exception)
    rng = np.random.default_rng(5)
    values = (0.4 + rng.random((90, 4)) * 4).astype(np.float32)
    classes = [UCI_CLASSES[k // 10 % 4] for k in range(90)]
    write_uci(root / "in" / "sensor_readings_4.data", values, classes)
    out["uci"] = root / "uci"
    result = run(
        "convert", root / "in" / "sensor_readings_4.data", "-o", out["uci"], "--name", "uci"
    )
    assert result.exit_code == 0, (result.output, result.exception)
    return out


def _facts(paths: list[Path], *extra: object) -> list[dict[str, Any]]:
    result = run("compare", *paths, "--format", "json", *extra)
    assert result.exit_code == 0, (result.output, result.exception)
    out: list[dict[str, Any]] = json.loads(result.stdout)["datasets"]
    return out


def _pairs_corr(segments: list[Segment]) -> float:
    """Mean over sensors of the correlation of samples k and k + 1 inside one segment."""
    x = np.concatenate([s.ranges[:-1] for s in segments]).astype(np.float64)
    y = np.concatenate([s.ranges[1:] for s in segments]).astype(np.float64)
    return float(np.mean([np.corrcoef(x[:, i], y[:, i])[0, 1] for i in range(x.shape[1])]))


def _windows(root: Path) -> dict[str, list[set[int]]]:
    """Per split, the set of sample indices each instance covers (one recording)."""
    meta = json.loads((root / "dataset.json").read_text("utf-8"))
    out: dict[str, list[set[int]]] = {}
    for split in ("train", "validation", "test"):
        out[split] = []
        for shard in meta["splits"][split]["shards"]:
            for end in pq.read_table(root / shard["path"]).column("end").to_pylist():
                out[split].append(set(range(end - LENGTH + 1, end + 1)))
    return out


def test_continuous_facts_match_the_samples(
    datasets: dict[str, Path], segments: list[Segment]
) -> None:
    random, block = _facts([datasets["random"], datasets["block"]])
    samples = np.concatenate([s.samples() for s in segments])
    _, hi = bounds()
    for d in (random, block):
        assert (d["sensors"], d["rate_hz"], d["recordings"]) == (16, 10.0, 1)
        assert d["samples"] == len(samples)
        assert math.isclose(d["duration_s"], len(samples) / 10.0)
        assert d["labels"]["kind"] == "continuous"
        changes = sum(
            int(((np.diff(s.linear) != 0) | (np.diff(s.angular) != 0)).sum()) for s in segments
        )
        assert d["labels"]["changes"] == changes
        assert d["labels"]["pairs"] == sum(len(s) - 1 for s in segments)
        saturated = samples[:, :16].astype(np.float64) >= 0.98 * hi.astype(np.float64)
        assert math.isclose(d["saturated_fraction"], float(saturated.mean()), rel_tol=1e-12)
        assert saturated[:, 3].sum() >= len(segments[0]) // 7  # the planted ones
        np.testing.assert_allclose(d["ranges"]["mean"], samples[:, :16].mean(axis=0), rtol=1e-6)
        np.testing.assert_allclose(d["ranges"]["maximum"], samples[:, :16].max(axis=0))
        assert math.isclose(d["neighbour_correlation"], _pairs_corr(segments), rel_tol=1e-9)
        assert len(d["autocorrelation"]["values"]) == 50
        by_label = {s["label"]: s for s in d["labels"]["summaries"]}
        assert math.isclose(by_label["angular"]["mean"], float(samples[:, 17].mean()), rel_tol=1e-6)
    for d, root in ((random, datasets["random"]), (block, datasets["block"])):
        wins = _windows(root)
        train = set().union(*wins["train"])
        sharing = sum(1 for w in wins["test"] if w & train)
        assert d["leakage"] == {
            "test_instances": len(wins["test"]),
            "sharing_with_train": sharing,
            "fraction": sharing / len(wins["test"]) if wins["test"] else None,
        }
        assert d["instances"] == {k: len(v) for k, v in wins.items()}
    assert random["leakage"]["sharing_with_train"] > 0
    assert block["leakage"]["sharing_with_train"] == 0


def test_class_facts_match_the_file(datasets: dict[str, Path]) -> None:
    (d,) = _facts([datasets["uci"]])
    assert (d["profile"], d["sensors"], d["rate_hz"], d["samples"]) == ("scitos-g5-4", 4, 9.0, 90)
    (hist,) = d["labels"]["histograms"]
    assert hist["categories"] == list(UCI_CLASSES)
    assert hist["counts"] == [30, 20, 20, 20]  # blocks of ten rows cycling through the classes
    assert d["labels"]["changes"] == 8 and d["labels"]["pairs"] == 89
    assert math.isclose(d["duration_s"], 90 / 9.0)


def test_table_markdown_and_plots(datasets: dict[str, Path], tmp_path: Path) -> None:
    paths = [datasets["random"], datasets["uci"]]
    table = run("compare", *paths)
    assert table.exit_code == 0, table.output
    lines = table.stdout.splitlines()
    assert "random@1.0.0" in lines[0] and "uci@1.0.0" in lines[0]
    assert any(ln.startswith("test instances sharing samples with train") for ln in lines)
    assert any("Move-Forward 30 (33.3 %)" in ln for ln in lines)
    md = run("compare", *paths, "--format", "markdown")
    assert md.exit_code == 0
    assert md.stdout.splitlines()[0] == "|  | random@1.0.0 | uci@1.0.0 |"
    assert all(ln.startswith("|") and ln.endswith("|") for ln in md.stdout.splitlines())
    pytest.importorskip("matplotlib")
    plots = tmp_path / "plots"
    facts = _facts(paths, "--plots", plots)
    assert len(facts) == 2
    names = sorted(p.name for p in plots.iterdir())
    assert names == ["autocorrelation.png", "labels.png", "ranges.png"]
    for p in plots.iterdir():
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_compare_refuses_a_missing_dataset(tmp_path: Path) -> None:
    result = run("compare", tmp_path / "nothing")
    assert result.exit_code == 2
    assert "nothing" in result.stderr and len(result.stderr.strip().splitlines()) == 1

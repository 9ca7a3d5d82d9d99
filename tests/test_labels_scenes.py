"""Class labels (the `action` column) and scene tags (the `scene` column) through the writer.

A stream is built by hand (as a class-labelled or simulator source would give it), written with
`write_dataset`, validated, read back with pyarrow and loaded; every value is compared with the
stream's own ground truth.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from studkit.convert import ConvertOptions, write_dataset
from studkit.loader import load
from studkit.profiles import Profile, load_profile
from studkit.recording import SampleOptions, from_stream
from studkit.sources.base import ScanStatus, SourceInfo, Stream
from studkit.splits import SplitMethod, SplitSettings
from studkit.validate import validate_dataset

N = 300
LENGTH = 12
CLASSES = ("Move-Forward", "Slight-Right-Turn", "Sharp-Right-Turn", "Slight-Left-Turn")


def _stream(profile: Profile, *, classes: bool, scenes: bool) -> Stream:
    rng = np.random.default_rng(3)
    n = profile.n_sensors
    t = 100.0 + np.arange(N) / profile.rate_hz
    lo, hi = profile.lower_bounds, profile.upper_bounds
    ranges = (lo + rng.random((N, n)) * (hi - lo) * 0.9).astype(np.float32)
    action = rng.integers(0, len(CLASSES), N).astype(np.int8)
    scene = np.array([f"scene-{k // 50}" for k in range(N)])
    nan = np.full(N, np.nan, np.float32)
    return Stream(
        info=SourceInfo("rec", "rec.jsonl", "test", "0" * 64, 0, {}, (t[0], t[-1])),
        scan_time=t,
        scan_status=np.full(N, ScanStatus.OK, np.int8),
        ranges=ranges,
        cmd_time=t.copy(),
        linear=nan if classes else rng.random(N).astype(np.float32),
        angular=nan if classes else rng.standard_normal(N).astype(np.float32),
        domain="sim" if scenes else "real",
        action=action if classes else None,
        scene=scene if scenes else None,
    )


def _write(tmp_path: Path, profile: Profile, stream: Stream) -> Path:
    options = ConvertOptions(
        profile=profile,
        samples=SampleOptions(length=LENGTH),
        split=SplitSettings(method=SplitMethod.RANDOM, seed=1),
    )
    result = from_stream(stream, profile, options.samples)
    root = tmp_path / "ds"
    root.mkdir()
    write_dataset(root, options, [result], [])
    return root


def _rows(root: Path) -> dict[str, list[object]]:
    tables = [pq.read_table(p) for p in sorted((root / "data").glob("*.parquet"))]
    cols: dict[str, list[object]] = {}
    for t in tables:
        for name in t.column_names:
            cols.setdefault(name, []).extend(t.column(name).to_pylist())
    return cols


@pytest.fixture
def class_profile() -> Profile:
    base = load_profile("p3dx")
    return replace(base, label_kind="classes", classes=CLASSES)


def test_class_labels_are_written_validated_and_loaded(
    tmp_path: Path, class_profile: Profile
) -> None:
    stream = _stream(class_profile, classes=True, scenes=False)
    assert stream.action is not None
    root = _write(tmp_path, class_profile, stream)
    report = validate_dataset(root)
    assert report.ok, [str(f) for f in report.findings]
    cols = _rows(root)
    assert "linear" not in cols and "angular" not in cols and "scene" not in cols
    for end, action in zip(cols["end"], cols["action"], strict=True):
        assert isinstance(end, int)
        assert action == stream.action[end - LENGTH + 1 : end + 1].tolist()
    ds = load(root, view="1d", split="train")
    ends = [int(i.split("/")[1]) for i in ds.instance_ids]
    _, y = ds.arrays()
    np.testing.assert_array_equal(y, stream.action[ends])


def test_scene_tags_are_the_newest_samples_scene(tmp_path: Path) -> None:
    profile = load_profile("p3dx")
    stream = _stream(profile, classes=False, scenes=True)
    assert stream.scene is not None
    root = _write(tmp_path, profile, stream)
    report = validate_dataset(root)
    assert report.ok, [str(f) for f in report.findings]
    cols = _rows(root)
    assert set(cols["domain"]) == {"sim"}
    for end, scene in zip(cols["end"], cols["scene"], strict=True):
        assert isinstance(end, int)
        assert scene == f"scene-{end // 50}"

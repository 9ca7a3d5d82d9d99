"""The dataset card: front matter that `huggingface_hub` parses and `datasets` loads by."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from dsbuild import build_dataset, read_meta, write_recordings
from huggingface_hub import DatasetCard

from studkit.card import render_card
from studkit.splits import SplitMethod, SplitSettings

# The real `datasets` library runs in a child process, offline, with its caches in a temporary
# folder, so its import and global state stay out of this test session.
HF_SCRIPT = """
import json, sys
import pyarrow.parquet as pq
from datasets import Features, load_dataset
root, cache, files = sys.argv[1], sys.argv[2], json.loads(sys.argv[3])
first = next(iter(files.values()))[0]
out = {"features": Features.from_arrow_schema(pq.read_schema(first))._to_yaml_list()}
by_card = load_dataset(root, cache_dir=cache)
by_files = load_dataset("parquet", data_files=files, cache_dir=cache)
out["splits"] = {"card": sorted(by_card), "files": sorted(by_files)}
out["same_features"] = all(by_card[s].features == by_files[s].features for s in files)
out["ids"] = {s: [list(d[s]["instance_id"]) for d in (by_card, by_files)] for s in files}
out["first"] = {s: [by_card[s][0]["ranges"], by_files[s][0]["ranges"]] for s in files}
print(json.dumps(out))
"""

CITATION_TITLE = (
    "Spatio-Temporal Ultrasonic Dataset: Learning Driving from Spatial and Temporal Ultrasonic Cues"
)


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("card-bags")
    write_recordings(folder)
    return folder


@pytest.fixture(scope="module")
def ds(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", "1700000000")
        out = tmp_path_factory.mktemp("card-ds") / "ds"
        return build_dataset(bags, out, SplitSettings(block_size=30))


def run_datasets(root: Path, files: dict[str, list[str]], tmp: Path) -> dict[str, Any]:
    """Run HF_SCRIPT offline with its caches under `tmp`; its JSON answer."""
    env = {
        **os.environ,
        "HF_DATASETS_OFFLINE": "1",
        "HF_HUB_OFFLINE": "1",
        "HF_HOME": str(tmp / "hf-home"),
        "HF_DATASETS_CACHE": str(tmp / "hf-cache"),
    }
    args = [str(root), str(tmp / "hf-cache"), json.dumps(files)]
    proc = subprocess.run(
        [sys.executable, "-c", HF_SCRIPT, *args],
        cwd=tmp,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.splitlines()[-1])  # type: ignore[no-any-return]


def _files(root: Path) -> dict[str, list[str]]:
    meta = read_meta(root)
    return {
        s: [str(root / sh["path"]) for sh in v["shards"]]
        for s, v in meta["splits"].items()
        if v["shards"]
    }


def _card_data(root: Path) -> dict[str, Any]:
    card = DatasetCard.load(root / "README.md")
    data: dict[str, Any] = card.data.to_dict()
    return data


def test_front_matter_fields(ds: Path) -> None:
    meta = read_meta(ds)
    data = _card_data(ds)
    assert data["license"] == "other"
    assert data["task_categories"] == ["robotics"]
    assert "ultrasonic" in data["tags"]
    total = sum(meta["splits"][s]["rows"] for s in meta["splits"])
    expected = "n<1K" if total < 1000 else "1K<n<10K"
    assert data["size_categories"] == [expected]
    (config,) = data["configs"]
    assert config["config_name"] == "default"
    files = {f["split"]: f["path"] for f in config["data_files"]}
    want = {s: [sh["path"] for sh in v["shards"]] for s, v in meta["splits"].items() if v["shards"]}
    assert files == want
    assert all((ds / p).is_file() for paths in files.values() for p in paths)


def test_dataset_info_matches_shards(ds: Path, tmp_path: Path) -> None:
    """Features as `datasets` itself derives them from the Parquet schema; counts and bytes."""
    meta = read_meta(ds)
    info = _card_data(ds)["dataset_info"]
    copy = Path(shutil.copytree(ds, tmp_path / "copy"))
    assert info["features"] == run_datasets(copy, _files(copy), tmp_path)["features"]
    splits = {s["name"]: s for s in info["splits"]}
    for name, split in meta["splits"].items():
        paths = [ds / sh["path"] for sh in split["shards"]]
        if not paths:
            assert name not in splits
            continue
        rows = sum(pq.ParquetFile(p).metadata.num_rows for p in paths)
        assert splits[name]["num_examples"] == rows
        assert splits[name]["num_bytes"] == sum(p.stat().st_size for p in paths)


def test_prose(ds: Path) -> None:
    meta = read_meta(ds)
    text = (ds / "README.md").read_text("utf-8")
    assert CITATION_TITLE in text
    assert "IROS" in text
    for sensor in meta["profile"]["sensors"]:
        assert f"| {sensor['name']} |" in text
    assert f"Scans read: {meta['counts']['scans_read']}" in text
    for reason in meta["counts"]["rejected"]:
        assert f"| {reason} |" in text
    assert "import studkit" in text
    assert "load_dataset" in text
    assert "## Version history" in text
    assert "Warning" not in text


def test_random_split_warns(ds: Path) -> None:
    meta: dict[str, Any] = read_meta(ds)
    meta["split"] = {**meta["split"], "method": SplitMethod.RANDOM.value}
    del meta["split"]["block_size"]
    assert "share raw samples" in render_card(meta)


def test_release_notes_in_history(ds: Path) -> None:
    meta = {**read_meta(ds), "release_notes": "first release, corridor runs"}
    assert f"- **{meta['version']}**: first release, corridor runs" in render_card(meta)


def test_card_is_reproducible(ds: Path, bags: Path, tmp_path: Path) -> None:
    meta = read_meta(ds)
    assert render_card(meta) == (ds / "README.md").read_text("utf-8")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", "1700000000")
        again = build_dataset(bags, tmp_path / "again", SplitSettings(block_size=30))
    for name in ("README.md", "dataset.json", "checksums.sha256"):
        assert (again / name).read_bytes() == (ds / name).read_bytes()


def test_datasets_library_loads_the_folder(ds: Path, tmp_path: Path) -> None:
    """`load_dataset(DIR)` (through the card) and `load_dataset("parquet", ...)` agree."""
    copy = Path(shutil.copytree(ds, tmp_path / "copy"))
    files = _files(copy)
    out = run_datasets(copy, files, tmp_path)
    assert out["splits"]["card"] == out["splits"]["files"] == sorted(files)
    assert out["same_features"]
    for split, paths in files.items():
        table = pq.read_table(paths)
        want = table.column("instance_id").to_pylist()
        assert out["ids"][split] == [want, want]
        first = table.column("ranges")[0].as_py()
        assert out["first"][split] == [first, first]
    assert sorted(p.name for p in copy.iterdir()) == sorted(p.name for p in ds.iterdir())

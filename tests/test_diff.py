"""`studkit diff` and the rule that a name and version is never reused for different data."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from dsbuild import (
    LENGTH,
    build_dataset,
    read_meta,
    save_shard,
    shards,
    values,
    with_values,
    write_meta,
    write_recordings,
)

from studkit.cli import cli
from studkit.convert import ConvertOptions, convert
from studkit.diff import Bump, diff_datasets, version_bump
from studkit.errors import VersionConflictError
from studkit.profiles import load_profile
from studkit.recording import SampleOptions
from studkit.splits import SplitSettings


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("diff-bags")
    write_recordings(folder)
    return folder


@pytest.fixture(scope="module")
def base(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_dataset(bags, tmp_path_factory.mktemp("diff") / "ds", SplitSettings(block_size=30))


@pytest.fixture
def copy(base: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(base, tmp_path / "copy"))


def _ids(root: Path, split: str) -> list[str]:
    paths = [root / p for p in shards(root, split)]
    ids: list[str] = pq.read_table(paths, columns=["instance_id"])["instance_id"].to_pylist()
    return ids


def test_identical(base: Path, copy: Path) -> None:
    d = diff_datasets(base, copy)
    assert d.bump is Bump.NONE
    for s in d.splits:
        assert s.same
        assert s.unchanged == len(_ids(base, s.split))


def test_changed_row_is_major(base: Path, copy: Path) -> None:
    rel = shards(copy, "train")[0]
    table = pq.read_table(copy / rel)
    ranges = values(table, "ranges")
    ranges[3, LENGTH - 1, 0] += 0.25
    save_shard(copy, rel, with_values(table, "ranges", ranges))
    d = diff_datasets(base, copy)
    train = next(s for s in d.splits if s.split == "train")
    assert train.changed == [table.column("instance_id")[3].as_py()]
    assert train.added == train.removed == []
    assert d.bump is Bump.MAJOR


def test_removed_rows_are_major(base: Path, copy: Path) -> None:
    rel = shards(copy, "validation")[0]
    table = pq.read_table(copy / rel)
    save_shard(copy, rel, table.slice(2), fix_rows=True)
    d = diff_datasets(base, copy)
    val = next(s for s in d.splits if s.split == "validation")
    assert val.removed == sorted(table.column("instance_id").to_pylist()[:2])
    assert d.bump is Bump.MAJOR
    back = next(s for s in diff_datasets(copy, base).splits if s.split == "validation")
    assert back.added == val.removed


def test_new_field_is_minor(base: Path, copy: Path) -> None:
    for split in ("train", "validation", "test"):
        for rel in shards(copy, split):
            table = pq.read_table(copy / rel)
            extra = pa.array(np.arange(table.num_rows, dtype=np.int32))
            save_shard(copy, rel, table.append_column("lap", extra))
    meta = read_meta(copy)
    meta["fields"]["lap"] = {
        "dtype": "int32",
        "shape": [],
        "unit": None,
        "axes": [],
        "description": "lap number",
    }
    write_meta(copy, meta)
    d = diff_datasets(base, copy)
    assert d.fields_added == ["lap"]
    assert d.same_instances
    assert d.bump is Bump.MINOR
    assert diff_datasets(copy, base).bump is Bump.MAJOR  # a field removed


def test_new_shard_layout_is_patch(bags: Path, base: Path, tmp_path: Path) -> None:
    options = ConvertOptions(
        load_profile("p3dx"),
        samples=SampleOptions(length=LENGTH),
        split=SplitSettings(block_size=30),
        max_shard_rows=100,
    )
    other = convert([bags], tmp_path / "other", options).path
    assert len(shards(other, "train")) != len(shards(base, "train"))
    d = diff_datasets(base, other)
    assert d.same_instances
    assert d.bump is Bump.PATCH


def test_version_bump_order() -> None:
    assert version_bump("1.0.0", "2.0.0") is Bump.MAJOR
    assert version_bump("1.0.0", "1.1.0") is Bump.MINOR
    assert version_bump("1.0.0", "1.0.1") is Bump.PATCH
    assert version_bump("1.0.0", "1.0.0") is Bump.NONE
    assert version_bump("1.2.0", "1.1.9") is Bump.NONE


def _options(block: int, version: str = "1.0.0") -> ConvertOptions:
    return ConvertOptions(
        load_profile("p3dx"),
        version=version,
        samples=SampleOptions(length=LENGTH),
        split=SplitSettings(block_size=block),
        refresh=True,
    )


def test_refresh_with_other_data_is_refused(bags: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    convert([bags], out, _options(30))
    convert([bags], out, _options(30))  # same data: refreshing is fine
    before = (out / "checksums.sha256").read_bytes()  # after it: its `created` may differ
    with pytest.raises(VersionConflictError, match=r"new --version \(a major bump\)"):
        convert([bags], out, _options(40))
    assert (out / "checksums.sha256").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]  # no staging folder left
    convert([bags], out, _options(40, version="2.0.0"))
    assert read_meta(out)["version"] == "2.0.0"
    convert([bags], out, dataclasses.replace(_options(30, "2.0.0"), refresh=False, overwrite=True))
    assert read_meta(out)["split"]["block_size"] == 30  # --overwrite replaces on purpose


def test_refresh_refused_under_home(bags: Path, studkit_home: Path) -> None:
    convert([bags], None, _options(30))
    result = CliRunner().invoke(
        cli,
        [
            "convert",
            str(bags),
            "--instance-length",
            str(LENGTH),
            "--block-size",
            "40",
            "--refresh",
        ],
    )
    assert result.exit_code == 2
    assert "already exists with different data" in result.output
    assert result.output.count("\n") == 1


def test_cli_diff(base: Path, copy: Path) -> None:
    rel = shards(copy, "train")[0]
    table = pq.read_table(copy / rel)
    save_shard(copy, rel, table.slice(1), fix_rows=True)
    meta = read_meta(copy)
    meta["version"] = "2.0.0"
    write_meta(copy, meta)
    result = CliRunner().invoke(cli, ["diff", str(base), str(copy)])
    assert result.exit_code == 0, result.output
    assert "train: +0 added, -1 removed" in result.output
    assert "needs a major bump; the version change is major" in result.output
    result = CliRunner().invoke(cli, ["diff", str(base), str(copy), "--json"])
    data = json.loads(result.output)
    assert data["bump"] == "major"
    assert data["splits"]["train"]["removed"] == [table.column("instance_id")[0].as_py()]

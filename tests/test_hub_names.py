"""Local names with versions and version patterns: `stud==1.0.0`, `stud==1.*`, `stud==1.2.*`."""

from __future__ import annotations

from pathlib import Path

import pytest
from dsbuild import build_dataset, read_meta, write_meta, write_recordings

from studkit.errors import DatasetNotFoundError
from studkit.loader import resolve_dataset
from studkit.splits import SplitSettings

VERSIONS = ("1.2.0", "1.10.0", "1.10.1-rc.1", "2.0.0", "0.9.0")


@pytest.fixture(scope="module")
def home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One real dataset copied under several version folders, each claiming its version."""
    root = tmp_path_factory.mktemp("names")
    (root / "bags").mkdir()
    write_recordings(root / "bags")
    base = build_dataset(root / "bags", root / "base", SplitSettings(block_size=30))
    for v in VERSIONS:
        target = root / "home" / "datasets" / "mine" / v
        target.mkdir(parents=True)
        for p in base.rglob("*"):
            if p.is_file():
                (target / p.relative_to(base)).parent.mkdir(parents=True, exist_ok=True)
                (target / p.relative_to(base)).write_bytes(p.read_bytes())
        write_meta(target, {**read_meta(target), "version": v})
    return root / "home"


@pytest.mark.parametrize(
    ("source", "version"),
    [
        ("mine", "2.0.0"),
        ("mine==1.2.0", "1.2.0"),
        ("mine==1.10.1-rc.1", "1.10.1-rc.1"),
        ("mine==1.*", "1.10.0"),
        ("mine==1.2.*", "1.2.0"),
        ("mine==0.*", "0.9.0"),
        ("mine@1.10.0", "1.10.0"),
    ],
)
def test_name_and_version(
    home: Path, monkeypatch: pytest.MonkeyPatch, source: str, version: str
) -> None:
    monkeypatch.setenv("STUDKIT_HOME", str(home))
    root = resolve_dataset(source)
    assert root == home / "datasets" / "mine" / version
    assert read_meta(root)["version"] == version


@pytest.mark.parametrize("source", ["mine==3.*", "mine==1.3.0", "mine==1.11.*"])
def test_no_match(home: Path, monkeypatch: pytest.MonkeyPatch, source: str) -> None:
    monkeypatch.setenv("STUDKIT_HOME", str(home))
    with pytest.raises(DatasetNotFoundError, match=r"available: 0\.9\.0, 1\.2\.0, 1\.10\.0"):
        resolve_dataset(source)


def test_not_a_pattern(home: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("STUDKIT_HOME", str(home))
    with pytest.raises(DatasetNotFoundError, match="is not a dataset name"):
        resolve_dataset("mine==1.x")

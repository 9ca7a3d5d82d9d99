"""Publishing to and loading from the Hub, over real HTTP with the real `huggingface_hub` client.

`tests/hubserver.py` stands in for the Hugging Face Hub's HTTP API: a threaded server on
127.0.0.1 that answers the endpoints the client calls (repo create/info, preupload, LFS batch
upload, NDJSON commit, refs, tags, tree, paths-info, resolve). Nothing here reaches the internet.
"""

from __future__ import annotations

import hashlib
import shutil
from collections.abc import Iterator
from pathlib import Path

import huggingface_hub.constants as hf_constants
import numpy as np
import pytest
from click.testing import CliRunner, Result
from dsbuild import build_dataset, read_meta, shards, write_recordings
from hubserver import FakeHub, running

from studkit import load
from studkit.cli import cli
from studkit.errors import ChecksumError, DatasetNotFoundError, HubError
from studkit.hub import catalogue
from studkit.loader import resolve_dataset
from studkit.splits import SplitSettings
from studkit.validate import validate_dataset

TOKEN = "hf_test_write_token"


@pytest.fixture(scope="module")
def hub() -> Iterator[FakeHub]:
    with running({TOKEN}) as state:
        yield state


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("hub-bags")
    write_recordings(folder)
    return folder


@pytest.fixture(scope="module")
def ds(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_dataset(
        bags, tmp_path_factory.mktemp("hub-ds") / "ds", SplitSettings(block_size=30)
    )


@pytest.fixture(scope="module")
def other(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Version 1.0.0 again, split differently: other content under the same version."""
    out = tmp_path_factory.mktemp("hub-other") / "ds"
    return build_dataset(bags, out, SplitSettings(block_size=40))


@pytest.fixture(autouse=True)
def env(hub: FakeHub, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Token, endpoint and a fresh Hugging Face cache per test; no Xet, no stored login."""
    cache = tmp_path / "hf-cache"
    monkeypatch.setattr(hf_constants, "HF_HUB_DISABLE_XET", True)
    monkeypatch.setattr(hf_constants, "HF_HUB_CACHE", str(cache))
    monkeypatch.setattr(hf_constants, "HF_TOKEN_PATH", str(tmp_path / "no-token"))
    monkeypatch.setattr(hf_constants, "HF_STORED_TOKENS_PATH", str(tmp_path / "no-tokens"))
    monkeypatch.setenv("HF_TOKEN", TOKEN)
    monkeypatch.setenv("HF_ENDPOINT", hub.base)
    monkeypatch.setenv("STUDKIT_HOME", str(tmp_path / "home"))
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    monkeypatch.delenv("STUDKIT_DEBUG", raising=False)
    return cache


def studkit(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def _publish(root: Path, repo: str, *extra: str) -> Result:
    return studkit("publish", root, "--repo-id", repo, *extra)


def _one_line_error(result: Result, text: str) -> None:
    assert result.exit_code == 2, result.output
    assert result.output.startswith("studkit: error: ")
    assert text in result.output
    assert result.output.count("\n") == 1
    assert TOKEN not in result.output


def _files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def test_dry_run_touches_nothing(hub: FakeHub, ds: Path) -> None:
    before = len(hub.calls)
    result = _publish(ds, "ns/dry", "--dry-run")
    assert result.exit_code == 0, result.output
    files = _files(ds)
    assert f"{len(files)} files, {sum(len(b) for b in files.values())} bytes" in result.output
    assert "tag v1.0.0" in result.output
    for rel, data in files.items():
        assert f"{len(data):>12}  {rel}" in result.output
    assert len(hub.calls) == before
    assert "ns/dry" not in hub.repos


def test_round_trip(hub: FakeHub, ds: Path, env: Path) -> None:
    result = _publish(ds, "ns/round")
    assert result.exit_code == 0, result.output
    assert "as v1.0.0" in result.output
    repo = hub.repos["ns/round"]
    remote = repo.commits[repo.tags["v1.0.0"]]
    assert {k: v for k, v in remote.items() if k != ".gitattributes"} == _files(ds)
    assert any(c.startswith("---\n") for c in hub.validated)  # the card went through validation
    assert ("PUT", f"/lfs-upload/{read_meta(ds)['splits']['train']['shards'][0]['sha256']}") in (
        hub.calls
    )

    for source, rev in (("hf://ns/round", "v1.0.0"), ("hf://ns/round@v1.0.0", None)):
        for split in ("train", "validation", "test"):
            mine = load(ds, split=split, view="1d", size=None)
            theirs = load(source, revision=rev, split=split, view="1d", size=None)
            assert theirs.instance_ids == mine.instance_ids
            xa, ya = mine.arrays()
            xb, yb = theirs.arrays()
            np.testing.assert_array_equal(xa, xb)
            np.testing.assert_array_equal(ya, yb)
    snapshot = resolve_dataset("hf://ns/round@v1.0.0")
    assert env in snapshot.parents
    assert validate_dataset(snapshot).ok


def test_second_publish_is_refused(hub: FakeHub, ds: Path, other: Path) -> None:
    assert _publish(ds, "ns/twice").exit_code == 0
    repo = hub.repos["ns/twice"]
    tagged, commits = repo.tags["v1.0.0"], len(repo.commits)
    _one_line_error(_publish(ds, "ns/twice"), "already published with this content")
    _one_line_error(_publish(other, "ns/twice"), "already exists with other content")
    assert repo.tags == {"v1.0.0": tagged}
    assert len(repo.commits) == commits


def test_tampered_download_is_refused(hub: FakeHub, ds: Path, env: Path) -> None:
    assert _publish(ds, "ns/tamper").exit_code == 0
    rel = shards(ds, "train")[0]
    good = (ds / rel).read_bytes()
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0xFF
    hub.tamper("ns/tamper", rel, bytes(bad))
    try:
        with pytest.raises(ChecksumError, match=rf"{rel}: sha256 differs.*removed and not used"):
            load("hf://ns/tamper@v1.0.0")
        snapshots = list(env.glob("datasets--ns--tamper/snapshots/*"))
        assert snapshots == []
        result = studkit("info", "hf://ns/tamper@v1.0.0")
        _one_line_error(result, "does not match its checksums.sha256")
    finally:
        hub.tampered = None
    root = resolve_dataset("hf://ns/tamper@v1.0.0")
    assert (
        hashlib.sha256((Path(root) / rel).read_bytes()).hexdigest()
        == hashlib.sha256(good).hexdigest()
    )


def test_failed_verification_leaves_no_tag(hub: FakeHub, ds: Path) -> None:
    hub.drop = {"report.json"}
    try:
        result = _publish(ds, "ns/lossy")
    finally:
        hub.drop = set()
    _one_line_error(result, "report.json: missing")
    assert "was not tagged" in result.output
    assert hub.repos["ns/lossy"].tags == {}


def test_create_pr_is_not_tagged(hub: FakeHub, ds: Path) -> None:
    assert _publish(ds, "ns/pr").exit_code == 0
    repo = hub.repos["ns/pr"]
    tags = dict(repo.tags)
    result = _publish(ds, "ns/pr", "--create-pr", "--revision", "main")
    # The same version is tagged already: refused before any upload.
    _one_line_error(result, "already published")
    fresh = _publish(ds, "ns/pr2", "--create-pr")
    assert fresh.exit_code == 0, fresh.output
    assert "discussions/1" in fresh.output
    assert hub.repos["ns/pr2"].tags == {}
    assert "refs/pr/1" in hub.repos["ns/pr2"].branches
    assert repo.tags == tags


def test_bad_token(ds: Path, hub: FakeHub, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("HF_TOKEN")
    _one_line_error(_publish(ds, "ns/tok"), "no Hugging Face token")
    monkeypatch.setenv("HF_TOKEN", "hf_wrong")
    result = _publish(ds, "ns/tok")
    _one_line_error(result, "refused the token (401)")
    assert "hf_wrong" not in result.output
    assert "ns/tok" not in hub.repos


def test_bad_repo_id(ds: Path) -> None:
    for bad in ("stud", "a/b/c", "ns/", "-x/y"):
        _one_line_error(_publish(ds, bad), "is not NAMESPACE/NAME")


def test_invalid_dataset(ds: Path, tmp_path: Path, hub: FakeHub) -> None:
    copy = Path(shutil.copytree(ds, tmp_path / "copy"))
    (copy / shards(copy, "train")[0]).write_bytes(b"not parquet")
    _one_line_error(_publish(copy, "ns/invalid"), "does not validate")
    assert "ns/invalid" not in hub.repos


def test_unreachable_endpoint(ds: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    dead = "http://127.0.0.1:9"
    _one_line_error(_publish(ds, "ns/dead", "--endpoint", dead), f"cannot reach {dead}")
    monkeypatch.setenv("HF_ENDPOINT", dead)
    with pytest.raises(HubError, match="cannot reach"):
        load("hf://ns/dead")


def test_missing_revision(ds: Path, hub: FakeHub) -> None:
    _one_line_error(_publish(ds, "ns/rev", "--revision", "nope"), "no revision 'nope'")
    assert "ns/rev" not in hub.repos
    assert _publish(ds, "ns/rev").exit_code == 0
    _one_line_error(_publish(ds, "ns/rev", "--revision", "dev"), "no revision 'dev'")
    assert list(hub.repos["ns/rev"].tags) == ["v1.0.0"]
    with pytest.raises(HubError, match=r"no revision 'v9\.9\.9'"):
        load("hf://ns/rev", revision="v9.9.9")
    with pytest.raises(HubError, match="no such dataset repository"):
        load("hf://ns/absent")


def test_catalogue_name(
    ds: Path, hub: FakeHub, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    assert _publish(ds, "ns/catalogued").exit_code == 0
    monkeypatch.setitem(catalogue.CATALOGUE, "stud", "ns/catalogued")
    mine = load(ds)
    assert load("stud").instance_ids == mine.instance_ids
    assert load("stud==1.0.0").instance_ids == mine.instance_ids
    with pytest.raises(DatasetNotFoundError, match="fetching hf://ns/catalogued failed"):
        load("stud==2.0.0")
    monkeypatch.setenv("HF_ENDPOINT", "http://127.0.0.1:9")
    monkeypatch.setattr(hf_constants, "HF_HUB_CACHE", str(tmp_path / "empty-cache"))
    with pytest.raises(DatasetNotFoundError, match="set HF_ENDPOINT to a reachable Hub"):
        load("stud")

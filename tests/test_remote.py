"""Remote datasets: convert to an object store, load / validate / info from it in place.

`s3_endpoint` (tests/s3server.py) is moto's standalone S3 server on 127.0.0.1: it stands in for
Amazon S3 or any S3-compatible store (MinIO, Ceph, R2). The real s3fs / botocore clients talk
to it over HTTP with the usual AWS_* variables, so credentials, endpoint errors, ranged GETs and
server-side copies take the same code paths as against a real store. `tests/hubserver.py`
stands in for the Hugging Face Hub's HTTP API (with ranged resolve requests), read through the
real `HfFileSystem`. Nothing here reaches the internet.

Ground truth is the local conversion of the same recordings (tests/conftest.py's `converted`),
its files' bytes, and the shards read back with plain pyarrow.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import huggingface_hub.constants as hf_constants
import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner, Result
from dsbuild import newest_1d
from groundtruth import CORPUS_BLOCK_SIZE, Corpus
from hubserver import FakeHub, running
from legacy import assert_one_line_error
from s3server import S3Endpoint

import studkit
import studkit.format.shards as shard_writer
from studkit.cli import cli
from studkit.convert import ConvertOptions, ConvertResult, convert
from studkit.errors import (
    ChecksumError,
    DatasetFormatError,
    DatasetNotFoundError,
    DatasetWriteError,
    OutputExistsError,
    StorageError,
    UsageError,
    VersionConflictError,
)
from studkit.profiles import Profile
from studkit.resolve import resolve_dataset
from studkit.splits import SplitSettings
from studkit.store import Location
from studkit.validate import validate_dataset

EPOCH = "1700000000"
SPLITS = ("train", "validation", "test")
VIEWS: tuple[tuple[str, dict[str, Any]], ...] = (
    ("1d", {}),
    ("2d", {"size": None, "target": "both"}),
    ("3d", {"length": 4, "size": (9, 20), "normalize": "paper"}),
)
TOKEN = "hf_remote_test_token"


# --------------------------------------------------------------------------- helpers


def studkit_cli(*args: str | Path) -> Result:
    return CliRunner().invoke(cli, [str(a) for a in args])


def local_files(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def remote_files(s3: S3Endpoint, prefix: str) -> dict[str, bytes]:
    """Every object under `bucket/prefix/`, read with a fresh s3fs (not studkit's code)."""
    fs = s3.fs()
    base = f"{s3.bucket}/{prefix.strip('/')}/"
    return {str(k)[len(base) :]: bytes(fs.cat_file(k)) for k in fs.find(base)}


def keys(s3: S3Endpoint, prefix: str = "") -> list[str]:
    fs = s3.fs()
    base = f"{s3.bucket}/{prefix}".rstrip("/")
    return sorted(str(k)[len(s3.bucket) + 1 :] for k in fs.find(base))


def upload(s3: S3Endpoint, local: Path, prefix: str) -> str:
    """A local dataset folder copied to S3 with s3fs; its URL."""
    fs = s3.fs()
    for rel, data in local_files(local).items():
        fs.pipe_file(f"{s3.bucket}/{prefix}/{rel}", data)
    return f"s3://{s3.bucket}/{prefix}"


def options(p3dx: Profile, **kw: Any) -> ConvertOptions:
    """The options of the session's `converted` fixture, changed by `kw`."""
    kw.setdefault("split", SplitSettings(block_size=CORPUS_BLOCK_SIZE))
    return ConvertOptions(profile=p3dx, **kw)


def assert_same_data(mine: studkit.StudDataset, theirs: studkit.StudDataset) -> None:
    """Every instance: ids, all arrays, a shuffled pass and a scattered take."""
    assert theirs.instance_ids == mine.instance_ids
    xa, ya = mine.arrays()
    xb, yb = theirs.arrays()
    np.testing.assert_array_equal(xa, xb)
    np.testing.assert_array_equal(ya, yb)
    for (x1, y1), (x2, y2) in zip(
        mine.batches(7, shuffle=True, seed=3), theirs.batches(7, shuffle=True, seed=3), strict=True
    ):
        np.testing.assert_array_equal(x1, x2)
        np.testing.assert_array_equal(y1, y2)


class GetLog:
    """Every S3 GetObject the process makes: (key, Range header or None, bytes returned).

    It wraps s3fs's one entry point to the S3 API, so it sees whatever studkit reads, whichever
    s3fs method it goes through.
    """

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        import s3fs

        self.calls: list[tuple[str, str | None, int]] = []
        original = s3fs.S3FileSystem._call_s3
        log = self.calls

        async def spy(fs: Any, method: str, *args: Any, **kwargs: Any) -> Any:
            out = await original(fs, method, *args, **kwargs)
            if method == "get_object":
                log.append((str(kwargs["Key"]), kwargs.get("Range"), int(out["ContentLength"])))
            return out

        monkeypatch.setattr(s3fs.S3FileSystem, "_call_s3", spy)

    def of(self, key_suffix: str) -> list[tuple[str | None, int]]:
        return [(r, n) for k, r, n in self.calls if k.endswith(key_suffix)]


# --------------------------------------------------------------------------- convert -> S3


def test_convert_to_s3_then_load_every_split_and_view(
    corpus: Corpus,
    converted: ConvertResult,
    p3dx: Profile,
    s3_endpoint: S3Endpoint,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)
    url = f"s3://{s3_endpoint.bucket}/stud/1.0.0"
    result = convert([corpus.root], url, options(p3dx))
    assert result.url == url and result.where == url
    assert result.meta == converted.meta
    # The same files, byte for byte, as the local conversion; nothing else beside them.
    assert remote_files(s3_endpoint, "stud/1.0.0") == local_files(converted.path)
    assert [k for k in keys(s3_endpoint) if not k.startswith("stud/1.0.0/")] == []
    for split in SPLITS:
        for view, kw in VIEWS:
            mine = studkit.load(converted.path, split=split, view=view, **kw)
            theirs = studkit.load(url, split=split, view=view, **kw)
            assert isinstance(theirs.path, Location) and theirs.remote
            assert theirs.url == url and len(theirs) == len(mine)
            assert_same_data(mine, theirs)
        x, y = studkit.load(url, split=split, view="1d").arrays()
        gx, gy = newest_1d(converted.path, split)
        np.testing.assert_array_equal(x, gx)
        np.testing.assert_array_equal(y, gy)


def test_validate_and_info_on_s3(converted: ConvertResult, s3_endpoint: S3Endpoint) -> None:
    url = upload(s3_endpoint, converted.path, "stud/1.0.0")
    local = validate_dataset(converted.path)
    result = studkit_cli("validate", url)
    assert result.exit_code == 0, result.output
    assert result.output == f"{url}: valid ({local.summary_line()})\n"
    as_json = json.loads(studkit_cli("validate", url, "--json").output)
    assert as_json["ok"] is True and as_json["root"] == url
    assert (
        as_json["summary"]
        == json.loads(studkit_cli("validate", converted.path, "--json").output)["summary"]
    )
    theirs, mine = studkit_cli("info", url), studkit_cli("info", converted.path)
    assert theirs.exit_code == 0, theirs.output
    assert theirs.output == mine.output.replace(f"({converted.path})", f"({url})")
    assert json.loads(studkit_cli("info", url, "--json").output) == converted.meta


def test_tampered_shard_fails_on_first_full_read_and_validate(
    converted: ConvertResult, s3_endpoint: S3Endpoint
) -> None:
    url = upload(s3_endpoint, converted.path, "stud/1.0.0")
    rel = converted.meta["splits"]["train"]["shards"][0]["path"]
    good = (converted.path / rel).read_bytes()
    bad = bytearray(good)
    bad[len(bad) // 3] ^= 0x01  # same size, one bit
    assert hashlib.sha256(bad).hexdigest() != hashlib.sha256(good).hexdigest()
    s3_endpoint.fs().pipe_file(f"{s3_endpoint.bucket}/stud/1.0.0/{rel}", bytes(bad))
    reads: list[Callable[[studkit.StudDataset], object]] = [
        lambda ds: ds.arrays(),
        lambda ds: next(iter(ds.batches(16))),
        lambda ds: ds.instance_ids,
    ]
    for read in reads:
        ds = studkit.load(url, split="train", view="1d")
        with pytest.raises(ChecksumError, match=rf"^{url}/{rel}: sha256 .* does not match"):
            read(ds)
    # The other splits' shards are untouched and read fine.
    assert (
        len(studkit.load(url, split="test").arrays()[0]) == converted.meta["splits"]["test"]["rows"]
    )
    result = studkit_cli("validate", url)
    assert result.exit_code == 1, result.output
    assert f"error: [checksum] {rel}: sha256 " in result.output
    assert "does not match checksums.sha256" in result.output
    assert result.output.strip().splitlines()[-1].startswith(f"{url}: INVALID")


@pytest.fixture(scope="module")
def grouped(corpus: Corpus, tmp_path_factory: pytest.TempPathFactory) -> ConvertResult:
    """The corpus with row groups of 64 rows: the train shard has many, and is > 64 KiB."""
    from studkit.profiles import load_profile

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(shard_writer, "ROW_GROUP_ROWS", 64)
        out = tmp_path_factory.mktemp("grouped") / "ds"
        return convert([corpus.root], out, options(load_profile("p3dx")))


def _group_span(path: Path, group: int, columns: tuple[str, ...]) -> tuple[int, int]:
    """[start, end) bytes from the first to the last column chunk of `columns` in one row group,
    from the footer (pyarrow): reads of those chunks (pyarrow may merge neighbours) lie inside."""
    rg = pq.ParquetFile(path).metadata.row_group(group)
    starts, ends = [], []
    for c in range(rg.num_columns):
        col = rg.column(c)
        if col.path_in_schema.split(".")[0] in columns:
            start = min(o for o in (col.dictionary_page_offset, col.data_page_offset) if o)
            starts.append(start)
            ends.append(start + col.total_compressed_size)
    return min(starts), max(ends)


def test_take_reads_only_the_row_groups_it_needs(
    grouped: ConvertResult, s3_endpoint: S3Endpoint, monkeypatch: pytest.MonkeyPatch
) -> None:
    url = upload(s3_endpoint, grouped.path, "grouped/1.0.0")
    shard = grouped.meta["splits"]["train"]["shards"][0]
    rel, size = shard["path"], shard["bytes"]
    md = pq.ParquetFile(grouped.path / rel).metadata
    assert md.num_row_groups >= 10 and size > 3 * 65536
    gets = GetLog(monkeypatch)
    ds = studkit.load(url, split="train", view="1d")
    wanted = np.array([64 * 5 + 3, 64 * 5 + 40, 64 * 5 + 1])  # all in row group 5
    x, y = ds.take(wanted)
    mine = studkit.load(grouped.path, split="train", view="1d")
    want_x, want_y = mine.take(wanted)
    np.testing.assert_array_equal(x, want_x)
    np.testing.assert_array_equal(y, want_y)
    reads = gets.of(rel)
    assert reads and all(r is not None for r, _ in reads), reads  # ranged GETs only
    footer = [(r, n) for r, n in reads if r == f"bytes={size - 65536}-{size - 1}"]
    assert len(footer) == 1, reads
    low, high = _group_span(grouped.path / rel, 5, ("ranges", "angular"))
    assert high - low < size / 8
    for r, n in reads:
        if (r, n) in footer:
            continue
        assert r is not None
        first = int(r.removeprefix("bytes=").split("-")[0])
        assert low <= first and first + n <= high, (r, low, high)
    assert sum(n for _, n in reads) < size / 2
    # Reading all of it afterwards fetches the shard whole, once, and verifies it.
    before = len(gets.of(rel))
    x_all, _ = ds.arrays()
    np.testing.assert_array_equal(x_all, mine.arrays()[0])
    assert gets.of(rel)[before:] == [(None, size)]


def test_a_take_that_touches_every_row_group_fetches_the_shard_whole(
    grouped: ConvertResult, s3_endpoint: S3Endpoint, monkeypatch: pytest.MonkeyPatch
) -> None:
    url = upload(s3_endpoint, grouped.path, "grouped/1.0.0")
    shard = grouped.meta["splits"]["train"]["shards"][0]
    rel, size = shard["path"], shard["bytes"]
    gets = GetLog(monkeypatch)
    ds = studkit.load(url, split="train", view="1d")
    every_group = np.arange(0, shard["rows"], 64)
    ds.take(every_group)
    assert [(r, n) for r, n in gets.of(rel) if r is None] == [(None, size)]
    bad = bytearray((grouped.path / rel).read_bytes())
    bad[100] ^= 0x40
    s3_endpoint.fs().pipe_file(f"{s3_endpoint.bucket}/grouped/1.0.0/{rel}", bytes(bad))
    fresh = studkit.load(url, split="train", view="1d")
    fresh.take([3])  # one row group: ranged reads, not hashed
    with pytest.raises(ChecksumError, match=rel):
        fresh.take(every_group)


def test_remote_dataset_pickles_and_feeds_torch(
    converted: ConvertResult, s3_endpoint: S3Endpoint
) -> None:
    """DataLoader workers get a pickled copy that reopens the store; the sharded iterable reads
    every instance once."""
    torch = pytest.importorskip("torch")
    url = upload(s3_endpoint, converted.path, "stud/1.0.0")
    ds = studkit.load(url, split="train", view="1d")
    ds.take([0, 5])
    clone = pickle.loads(pickle.dumps(ds))
    assert clone.remote and clone.url == url
    want_x, want_y = studkit.load(converted.path, split="train", view="1d").arrays()
    np.testing.assert_array_equal(clone.arrays()[0], want_x)
    pairs = list(ds.torch(shuffle=False))
    np.testing.assert_array_equal(torch.stack([x for x, _ in pairs]).numpy(), want_x)
    np.testing.assert_array_equal(torch.stack([y for _, y in pairs]).numpy(), want_y)


def test_file_url_is_the_local_fast_path(converted: ConvertResult) -> None:
    url = converted.path.as_uri()
    assert url.startswith("file://")
    ds = studkit.load(url, split="train", view="1d")
    assert ds.path == converted.path and not ds.remote
    assert_same_data(studkit.load(converted.path, split="train", view="1d"), ds)
    result = studkit_cli("validate", url)
    assert result.exit_code == 0 and f"{converted.path}: valid" in result.output, result.output
    assert studkit_cli("info", url).output == studkit_cli("info", converted.path).output


# --------------------------------------------------------------------------- replacing


def test_existing_remote_dataset_is_kept_unless_overwrite(
    corpus: Corpus,
    converted: ConvertResult,
    p3dx: Profile,
    s3_endpoint: S3Endpoint,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)
    url = upload(s3_endpoint, converted.path, "stud/1.0.0")
    with pytest.raises(OutputExistsError, match=rf"^{url}: dataset exists; pass --overwrite"):
        convert([corpus.root], url, options(p3dx))
    assert remote_files(s3_endpoint, "stud/1.0.0") == local_files(converted.path)
    # --overwrite with smaller shards: exactly the files of that version remain, no old shard.
    small = options(p3dx, max_shard_rows=100, overwrite=True)
    expected = convert([corpus.root], tmp_path / "small", options(p3dx, max_shard_rows=100))
    convert([corpus.root], url, small)
    assert remote_files(s3_endpoint, "stud/1.0.0") == local_files(expected.path)
    assert [k for k in keys(s3_endpoint) if ".partial-" in k] == []


def test_refresh_against_a_remote_target(
    corpus: Corpus,
    converted: ConvertResult,
    p3dx: Profile,
    s3_endpoint: S3Endpoint,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)
    url = upload(s3_endpoint, converted.path, "stud/1.0.0")
    # Other data under the same version (another split seed): refused, the target untouched.
    with pytest.raises(VersionConflictError, match=rf"^{url}: stud 1.0.0 already exists"):
        convert([corpus.root], url, options(p3dx, refresh=True, split=SplitSettings(seed=5)))
    assert remote_files(s3_endpoint, "stud/1.0.0") == local_files(converted.path)
    # The same instances in another shard layout (a patch): allowed.
    relaid = options(p3dx, max_shard_rows=300, refresh=True, release_notes="re-sharded")
    convert([corpus.root], url, relaid)
    expected = convert(
        [corpus.root],
        tmp_path / "relaid",
        options(p3dx, max_shard_rows=300, release_notes="re-sharded"),
    )
    assert remote_files(s3_endpoint, "stud/1.0.0") == local_files(expected.path)


def test_failure_while_publishing_leaves_no_dataset(
    corpus: Corpus, p3dx: Profile, s3_endpoint: S3Endpoint
) -> None:
    import s3fs

    async def broken_copy(*args: Any, **kwargs: Any) -> None:
        raise OSError("injected failure during the server-side copy")

    url = f"s3://{s3_endpoint.bucket}/stud/1.0.0"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(s3fs.S3FileSystem, "_cp_file", broken_copy)
        with pytest.raises(DatasetWriteError, match=rf"^{url}: cannot publish the dataset"):
            convert([corpus.root], url, options(p3dx))
    assert keys(s3_endpoint) == []  # no dataset.json, no staging prefix, nothing half-copied
    with pytest.raises(DatasetNotFoundError, match=r"it has no dataset\.json"):
        studkit.load(url)


def test_failure_before_the_target_is_touched_keeps_the_old_version(
    corpus: Corpus, p3dx: Profile, s3_endpoint: S3Endpoint
) -> None:
    """--overwrite that fails while removing the old dataset.json (the first change to the
    target) leaves the old version whole: same objects, same bytes, still loads."""
    import s3fs

    url = f"s3://{s3_endpoint.bucket}/stud/1.0.0"
    convert([corpus.root], url, options(p3dx))
    before = remote_files(s3_endpoint, "stud/1.0.0")

    async def broken_rm_file(*args: Any, **kwargs: Any) -> None:
        raise OSError("injected failure removing the old dataset.json")

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(s3fs.S3FileSystem, "_rm_file", broken_rm_file)
        s3fs.S3FileSystem.clear_instance_cache()  # sync methods are bound when an fs is made
        with pytest.raises(DatasetWriteError, match="injected failure"):
            convert([corpus.root], url, options(p3dx, overwrite=True))
    s3fs.S3FileSystem.clear_instance_cache()
    assert remote_files(s3_endpoint, "stud/1.0.0") == before
    assert not [k for k in keys(s3_endpoint) if ".partial-" in k]
    assert len(studkit.load(url, view="1d")) == before_rows(before)


def before_rows(files: dict[str, bytes]) -> int:
    meta = json.loads(files["dataset.json"])
    return int(meta["splits"]["train"]["rows"])


def test_killed_conversion_publishes_nothing(
    corpus: Corpus, s3_endpoint: S3Endpoint, tmp_path: Path
) -> None:
    """SIGKILL while the files go up under the staging prefix: no dataset.json at the target,
    which reads as absent; the next conversion to it goes through."""
    url = f"s3://{s3_endpoint.bucket}/stud/1.0.0"
    args = [sys.executable, "-m", "studkit.cli", "convert", str(corpus.root), "-o", url]
    args += ["--block-size", str(CORPUS_BLOCK_SIZE), "--max-shard-rows", "1"]
    env = {**os.environ, "STUDKIT_DEBUG": ""}
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen: list[str] = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            seen = keys(s3_endpoint, "stud/")
            if any(".1.0.0.partial-" in k for k in seen):
                break
            time.sleep(0.01)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
    assert all(k.startswith("stud/.1.0.0.partial-") for k in seen), seen
    after = keys(s3_endpoint, "stud/")
    assert "stud/1.0.0/dataset.json" not in after
    assert [k for k in after if k.startswith("stud/1.0.0/")] == []
    with pytest.raises(DatasetNotFoundError, match=rf"no studkit dataset at {url}: it has no"):
        studkit.load(url)
    assert_one_line_error(studkit_cli("info", url), url, "it has no dataset.json")
    # A later conversion is not blocked by the abandoned staging prefix beside the target.
    done = studkit_cli("convert", corpus.root, "-o", url, "--block-size", str(CORPUS_BLOCK_SIZE))
    assert done.exit_code == 0, done.output
    assert studkit_cli("validate", url).exit_code == 0


def test_inspect_and_validate_a_recording_behind_a_url(
    corpus: Corpus, s3_endpoint: S3Endpoint
) -> None:
    """`inspect URL` and `validate URL` of one bag on S3 say what they say of the local copy,
    but for the file name."""
    local = next(p for p in sorted(corpus.root.rglob("*.bag")) if p.is_file())
    url = f"s3://{s3_endpoint.bucket}/bags/{local.name}"
    s3_endpoint.fs().put_file(str(local), url.removeprefix("s3://"))
    for command in ("inspect", "validate"):
        mine, theirs = studkit_cli(command, local, "--json"), studkit_cli(command, url, "--json")
        assert (mine.exit_code, theirs.exit_code) == (0, 0), (mine.output, theirs.output)
        (want,), (got,) = json.loads(mine.stdout), json.loads(theirs.stdout)
        assert got.pop("file") == url
        want.pop("file")
        assert got == want


# --------------------------------------------------------------------------- bad input


def test_foreign_prefix_is_refused_for_convert(
    corpus: Corpus, s3_endpoint: S3Endpoint, p3dx: Profile
) -> None:
    fs = s3_endpoint.fs()
    fs.pipe_file(f"{s3_endpoint.bucket}/foreign/1.0.0/notes.txt", b"not ours")
    url = f"s3://{s3_endpoint.bucket}/foreign/1.0.0"
    result = studkit_cli("convert", corpus.root, "-o", url)
    assert_one_line_error(
        result, url, "holds 1 objects but no dataset.json", "choose an empty prefix"
    )
    assert keys(s3_endpoint) == ["foreign/1.0.0/notes.txt"]
    with pytest.raises(StorageError, match="not a studkit dataset"):
        convert([corpus.root], url, options(p3dx, overwrite=True))
    assert keys(s3_endpoint) == ["foreign/1.0.0/notes.txt"]


def test_foreign_prefix_is_absent_for_readers(s3_endpoint: S3Endpoint) -> None:
    s3_endpoint.fs().pipe_file(f"{s3_endpoint.bucket}/foreign/1.0.0/notes.txt", b"not ours")
    url = f"s3://{s3_endpoint.bucket}/foreign/1.0.0"
    with pytest.raises(DatasetNotFoundError, match=f"no studkit dataset at {url}"):
        studkit.load(url)
    for command in ("info", "validate"):
        assert_one_line_error(
            studkit_cli(command, url), url, "it has no dataset.json", "1 other objects"
        )
    empty = f"s3://{s3_endpoint.bucket}/nothing/here"
    assert_one_line_error(studkit_cli("info", empty), f"no studkit dataset at {empty}")


def test_dataset_json_that_is_not_studkit(s3_endpoint: S3Endpoint) -> None:
    s3_endpoint.fs().pipe_file(
        f"{s3_endpoint.bucket}/other/dataset.json", json.dumps({"name": "x"}).encode()
    )
    url = f"s3://{s3_endpoint.bucket}/other"
    with pytest.raises(DatasetFormatError, match="not a studkit dataset"):
        studkit.load(url)
    assert_one_line_error(studkit_cli("info", url), f"{url}/dataset.json", "not a studkit dataset")


def test_unreachable_endpoint(
    corpus: Corpus, converted: ConvertResult, p3dx: Profile, s3_endpoint: S3Endpoint
) -> None:
    import s3fs

    url = upload(s3_endpoint, converted.path, "stud/1.0.0")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("AWS_ENDPOINT_URL", "http://127.0.0.1:1")
        mp.setenv("AWS_MAX_ATTEMPTS", "1")  # no retries: fail at once
        s3fs.S3FileSystem.clear_instance_cache()
        for command in ("info", "validate"):
            assert_one_line_error(
                studkit_cli(command, url), url, "cannot reach the storage endpoint"
            )
        with pytest.raises(StorageError, match="AWS_ENDPOINT_URL"):
            studkit.load(url)
        with pytest.raises(StorageError, match="cannot reach the storage endpoint"):
            convert([corpus.root], f"s3://{s3_endpoint.bucket}/new/1.0.0", options(p3dx))
        result = studkit_cli("convert", corpus.root, "-o", f"s3://{s3_endpoint.bucket}/new")
        assert_one_line_error(result, "cannot reach the storage endpoint")
    s3fs.S3FileSystem.clear_instance_cache()
    assert keys(s3_endpoint, "new") == []


def test_missing_credentials(
    corpus: Corpus,
    converted: ConvertResult,
    p3dx: Profile,
    s3_endpoint: S3Endpoint,
    tmp_path: Path,
) -> None:
    import s3fs

    url = upload(s3_endpoint, converted.path, "stud/1.0.0")
    target = f"s3://{s3_endpoint.bucket}/new/1.0.0"
    with pytest.MonkeyPatch.context() as mp:
        for name in ("AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_SESSION_TOKEN"):
            mp.delenv(name, raising=False)
        mp.delenv("AWS_PROFILE", raising=False)
        mp.setenv("AWS_SHARED_CREDENTIALS_FILE", str(tmp_path / "no-credentials"))
        mp.setenv("AWS_CONFIG_FILE", str(tmp_path / "no-config"))
        s3fs.S3FileSystem.clear_instance_cache()
        for command in ("info", "validate"):
            assert_one_line_error(
                studkit_cli(command, url), url, "no credentials", "AWS_ACCESS_KEY_ID"
            )
        with pytest.raises(StorageError, match="no credentials"):
            studkit.load(url)
        with pytest.raises(StorageError, match="no credentials"):
            convert([corpus.root], target, options(p3dx))
        assert_one_line_error(studkit_cli("convert", corpus.root, "-o", target), "no credentials")
    s3fs.S3FileSystem.clear_instance_cache()
    assert keys(s3_endpoint, "new") == []


def test_missing_bucket(corpus: Corpus, p3dx: Profile, s3_endpoint: S3Endpoint) -> None:
    url = "s3://no-such-bucket-here/stud/1.0.0"
    assert_one_line_error(studkit_cli("info", url), url, "no such bucket")
    with pytest.raises(StorageError, match="no such bucket"):
        convert([corpus.root], url, options(p3dx))


# --------------------------------------------------------------------------- hf://datasets/


@pytest.fixture(scope="module")
def hub() -> Iterator[FakeHub]:
    with running({TOKEN}) as state:
        yield state


@pytest.fixture
def hub_env(hub: FakeHub, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> FakeHub:
    """Token and endpoint of the stand-in Hub, a fresh cache, no Xet, no stored login."""
    monkeypatch.setattr(hf_constants, "HF_HUB_DISABLE_XET", True)
    monkeypatch.setattr(hf_constants, "HF_HUB_CACHE", str(tmp_path / "hf-cache"))
    monkeypatch.setattr(hf_constants, "HF_TOKEN_PATH", str(tmp_path / "no-token"))
    monkeypatch.setattr(hf_constants, "HF_STORED_TOKENS_PATH", str(tmp_path / "no-tokens"))
    monkeypatch.setenv("HF_TOKEN", TOKEN)
    monkeypatch.setenv("HF_ENDPOINT", hub.base)
    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    monkeypatch.delenv("STUDKIT_DEBUG", raising=False)
    return hub


def _publish(root: Path, repo: str) -> None:
    result = studkit_cli("publish", root, "--repo-id", repo)
    assert result.exit_code == 0, result.output


def test_hub_dataset_streams_without_download(
    hub_env: FakeHub, grouped: ConvertResult, tmp_path: Path
) -> None:
    _publish(grouped.path, "ns/stream")
    url = "hf://datasets/ns/stream@v1.0.0"
    hub_env.reads.clear()
    for split in SPLITS:
        mine = studkit.load(grouped.path, split=split, view="1d")
        theirs = studkit.load(url, split=split, view="1d")
        assert theirs.remote and theirs.url == url
        assert_same_data(mine, theirs)
    assert not (tmp_path / "hf-cache").exists()  # read in place, nothing downloaded to a cache
    # A take reads the footer and one row group's chunks with Range requests.
    shard = grouped.meta["splits"]["train"]["shards"][0]
    hub_env.reads.clear()
    x, _ = studkit.load("hf://datasets/ns/stream", revision="v1.0.0", view="1d").take([70])
    np.testing.assert_array_equal(x, studkit.load(grouped.path, view="1d").take([70])[0])
    reads = [(first, n) for _, path, first, n in hub_env.reads if path == shard["path"]]
    assert reads and all(n < shard["bytes"] for _, n in reads), reads
    assert sum(n for _, n in reads) < shard["bytes"] / 2
    ok = studkit_cli("validate", url)
    assert ok.exit_code == 0, ok.output
    assert ok.output.startswith(f"{url}: valid")
    info = studkit_cli("info", url)
    assert info.exit_code == 0 and f"({url})" in info.output, info.output


def test_hub_tampered_shard(hub_env: FakeHub, grouped: ConvertResult) -> None:
    _publish(grouped.path, "ns/tampered")
    rel = grouped.meta["splits"]["train"]["shards"][0]["path"]
    bad = bytearray((grouped.path / rel).read_bytes())
    bad[len(bad) // 2] ^= 0xFF
    hub_env.tamper("ns/tampered", rel, bytes(bad))
    url = "hf://datasets/ns/tampered@v1.0.0"
    try:
        with pytest.raises(ChecksumError, match=f"{url}/{rel}: sha256"):
            studkit.load(url).arrays()
        result = studkit_cli("validate", url)
        assert result.exit_code == 1 and f"[checksum] {rel}: sha256" in result.output
    finally:
        hub_env.tampered = None


def test_hub_missing_dataset(hub_env: FakeHub) -> None:
    url = "hf://datasets/ns/absent@v1.0.0"
    assert_one_line_error(studkit_cli("info", url), f"no studkit dataset at {url}")


def test_hub_unreachable(hub_env: FakeHub, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HF_ENDPOINT", "http://127.0.0.1:9")
    url = "hf://datasets/ns/stream@v1.0.0"
    assert_one_line_error(
        studkit_cli("info", url), url, "cannot reach the storage endpoint", "HF_ENDPOINT"
    )


def test_local_only_commands_refuse_a_remote_url(
    converted: ConvertResult, s3_endpoint: S3Endpoint
) -> None:
    url = upload(s3_endpoint, converted.path, "stud/1.0.0")
    with pytest.raises(UsageError, match=rf"^{url}: this command reads local dataset folders"):
        resolve_dataset(url)
    assert resolve_dataset(converted.path.as_uri()) == converted.path

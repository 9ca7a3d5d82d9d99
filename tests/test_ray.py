"""Scale-out: `convert --executor ray`, URL inputs (file://, s3://) and `to_ray()`.

One local Ray (2 CPUs) serves the whole module. Ground truth comes from the test side: the
recordings of `dsbuild.write_recordings` have known segments, so the instance ids are counted
here; file digests are hashlib's; the 1-D view is rebuilt from the shards with pyarrow.
"""

from __future__ import annotations

import hashlib
import importlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner
from dsbuild import LENGTH, newest_1d, write_recordings
from legacy import write_uci
from s3server import S3Endpoint

import studkit
from studkit.cli import cli
from studkit.convert import ConvertOptions, ConvertResult, Skipped, convert, convert_all
from studkit.errors import ExecutorError, RecordingError, StorageError, UsageError
from studkit.executors import Executor, TaskFailure, run_map
from studkit.profiles import Profile
from studkit.recording import SampleOptions
from studkit.sources.discover import ReaderKind, discover
from studkit.splits import SplitSettings
from studkit.store import Location

ray = pytest.importorskip("ray")
pytestmark = [
    pytest.mark.filterwarnings("ignore::DeprecationWarning:ray.data"),
    pytest.mark.filterwarnings("ignore:The maximum number of concurrent tasks:UserWarning"),
]

EPOCH = "1700000000"
BLOCK = 60
SHARD_ROWS = 150
RECORDINGS = ("rec_a", "rec_b", "sub/rec_c")


def expected_ids() -> set[str]:
    """Every instance id before leakage drops: rec_a (420 scans, 200..202 missing) has segments
    of 200 and 217 samples, rec_b one of 300; window ends run from LENGTH - 1 per segment."""
    a = [*range(LENGTH - 1, 200), *range(200 + LENGTH - 1, 417)]
    b = list(range(LENGTH - 1, 300))
    ends = {"rec_a": a, "rec_b": b, "sub/rec_c": a}
    return {f"{rec}/{e}" for rec, es in ends.items() for e in es}


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def digests(root: Path, pattern: str = "*") -> dict[str, str]:
    """sha256 of every file below root (matching `pattern`), by relative path."""
    return {
        f.relative_to(root).as_posix(): sha256(f)
        for f in sorted(root.rglob(pattern))
        if f.is_file()
    }


def all_ids(root: Path) -> list[str]:
    return sorted(
        str(v)
        for f in sorted((root / "data").glob("*.parquet"))
        for v in pq.read_table(f, columns=["instance_id"]).column("instance_id").to_pylist()
    )


@pytest.fixture(scope="module")
def ray_cluster(request: pytest.FixtureRequest) -> Iterator[Any]:
    """A 2-CPU local Ray; its workers see the moto S3 endpoint's AWS_* (when moto is here)."""
    env: dict[str, str] = {}
    try:
        endpoint = str(request.getfixturevalue("_moto_server"))
    except pytest.skip.Exception:
        endpoint = ""
    if endpoint:
        env = {
            "AWS_ENDPOINT_URL": endpoint,
            "AWS_ACCESS_KEY_ID": "testing",
            "AWS_SECRET_ACCESS_KEY": "testing",
            "AWS_DEFAULT_REGION": "us-east-1",
            "AWS_EC2_METADATA_DISABLED": "true",
        }
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("RAY_ADDRESS", raising=False)
        ray.init(
            num_cpus=2,
            include_dashboard=False,
            log_to_driver=False,
            logging_level="ERROR",
            runtime_env={"env_vars": env},
        )
    ray_data = pytest.importorskip("ray.data")
    ray_data.DataContext.get_current().enable_progress_bars = False
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def bags(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """rec_a.bag (ROS1), rec_b/ (ROS2 mcap folder), sub/rec_c.bag; plus files the walk skips."""
    root = tmp_path_factory.mktemp("bags")
    write_recordings(root)
    (root / "sub").mkdir()
    shutil.copy(root / "rec_a.bag", root / "sub" / "rec_c.bag")
    shutil.copy(root / "rec_a.bag", root / ".hidden.bag")
    (root / ".cache").mkdir()
    shutil.copy(root / "rec_a.bag", root / ".cache" / "x.bag")
    (root / "notes.txt").write_text("not a recording\n")
    return root


@pytest.fixture(scope="module")
def bad_bags(bags: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The good recordings and a truncated bag."""
    root = tmp_path_factory.mktemp("bad")
    shutil.copy(bags / "rec_a.bag", root / "rec_a.bag")
    shutil.copytree(bags / "rec_b", root / "rec_b")
    data = (bags / "rec_a.bag").read_bytes()
    (root / "truncated.bag").write_bytes(data[: len(data) // 2])
    return root


def options(p3dx: Profile, **kw: Any) -> ConvertOptions:
    return ConvertOptions(
        p3dx,
        samples=SampleOptions(length=LENGTH),
        split=SplitSettings(block_size=BLOCK),
        max_shard_rows=SHARD_ROWS,
        **kw,
    )


@pytest.fixture(scope="module")
def local_ds(bags: Path, p3dx: Profile, tmp_path_factory: pytest.TempPathFactory) -> ConvertResult:
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", EPOCH)
        return convert([bags], tmp_path_factory.mktemp("local") / "ds", options(p3dx))


# --------------------------------------------------------------------------- executors


def test_local_conversion_has_the_expected_instances(local_ds: ConvertResult) -> None:
    ids = all_ids(local_ds.path)
    assert len(ids) == len(set(ids))
    assert set(ids) <= expected_ids()
    assert len(ids) + local_ds.meta["counts"]["dropped_for_leakage"] == len(expected_ids())
    assert [s["recording"] for s in local_ds.meta["sources"]] == list(RECORDINGS)


@pytest.mark.usefixtures("ray_cluster")
def test_ray_executor_writes_identical_bytes(
    bags: Path,
    p3dx: Profile,
    local_ds: ConvertResult,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)
    out = convert([bags], tmp_path / "ds", options(p3dx, executor="ray", jobs=2))
    want = digests(local_ds.path)
    assert len([k for k in want if k.startswith("data/")]) > 3
    assert digests(out.path) == want
    assert ray.is_initialized()  # the module's Ray was reused, not shut down


@pytest.mark.usefixtures("ray_cluster")
def test_bad_recording_is_skipped_alike(
    bad_bags: Path, p3dx: Profile, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)
    local = convert([bad_bags], tmp_path / "local", options(p3dx, skip_bad=True))
    remote = convert([bad_bags], tmp_path / "ray", options(p3dx, skip_bad=True, executor="ray"))
    assert [s.file for s in local.skipped] == [str(bad_bags / "truncated.bag")]
    assert remote.skipped == local.skipped
    assert digests(remote.path) == digests(local.path)
    # Without --skip-bad both raise the same one-line error naming the bag.
    errors = []
    for executor in ("local", "ray"):
        with pytest.raises(RecordingError) as info:
            convert([bad_bags], tmp_path / f"x-{executor}", options(p3dx, executor=executor))
        errors.append(str(info.value))
        assert not (tmp_path / f"x-{executor}").exists()
    assert errors[0] == errors[1]
    assert errors[0].startswith(str(bad_bags / "truncated.bag") + ": ")


@pytest.mark.usefixtures("ray_cluster")
def test_crashed_task_is_retried(tmp_path: Path) -> None:
    marker = tmp_path / "crashed-once"

    def square_after_one_crash(a: int) -> int:
        # The first try of the task for 2 kills its worker process outright.
        if a == 2 and not marker.exists():
            marker.touch()
            os._exit(1)
        return a * a

    got = run_map(square_after_one_crash, [1, 2, 3], Executor("ray", max_retries=2))
    assert got == [1, 4, 9]
    assert marker.exists()


@pytest.mark.usefixtures("ray_cluster")
def test_task_failing_every_try_is_a_failure_not_a_loss() -> None:
    def always_crash(a: int) -> int:
        if a == 1:
            os._exit(1)
        return a

    got = run_map(always_crash, [0, 1, 2], Executor("ray", max_retries=1))
    assert got[0] == 0 and got[2] == 2
    failure = got[1]
    assert isinstance(failure, TaskFailure)
    assert failure.tries == 2


@pytest.mark.usefixtures("ray_cluster")
def test_task_exception_is_the_original_error() -> None:
    def fail(a: int) -> int:
        raise StorageError(f"s3://b/{a}: no such bucket; create it or check the URL")

    with pytest.raises(StorageError) as info:
        run_map(fail, [7], Executor("ray"))
    assert str(info.value) == "s3://b/7: no such bucket; create it or check the URL"
    assert type(info.value) is StorageError


def test_task_failure_becomes_a_recording_error(
    bags: Path, p3dx: Profile, monkeypatch: pytest.MonkeyPatch
) -> None:
    """convert_all names the recording whose Ray task failed; --skip-bad lists it."""
    convert_module = importlib.import_module("studkit.convert")  # studkit.convert is the function
    real = convert_module.run_map

    def one_lost(fn: Any, args: Any, executor: Any) -> list[Any]:
        out: list[Any] = real(fn, args, Executor())
        out[1] = TaskFailure(4, "WorkerCrashedError: the worker died unexpectedly")
        return out

    monkeypatch.setattr(convert_module, "run_map", one_lost)
    recs = discover([bags])
    results, skipped = convert_all(recs, options(p3dx, skip_bad=True, executor="ray"))
    reason = (
        "conversion failed on the Ray cluster after 4 tries: "
        "WorkerCrashedError: the worker died unexpectedly"
    )
    assert skipped == [Skipped(str(bags / "rec_b"), reason)]
    assert [r.recording for r in results] == ["rec_a", "sub/rec_c"]
    with pytest.raises(RecordingError, match="after 4 tries") as info:
        convert_all(recs, options(p3dx, executor="ray"))
    assert info.value.path == str(bags / "rec_b")


def test_unreachable_address_is_one_line(bags: Path, tmp_path: Path) -> None:
    out = tmp_path / "ds"
    args = ["convert", str(bags), "-o", str(out), "--executor", "ray", "--address", "127.0.0.1:1"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("studkit: error: cannot reach a Ray cluster at 127.0.0.1:1 (")
    assert "ray start --head" in lines[0]
    assert "Traceback" not in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_address_needs_the_ray_executor(bags: Path, tmp_path: Path) -> None:
    args = ["convert", str(bags), "-o", str(tmp_path / "ds"), "--address", "auto"]
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 2
    assert "--address" in result.stderr and "--executor ray" in result.stderr
    with pytest.raises(UsageError, match="not auto or HOST:PORT"):
        run_map(abs, [1], Executor("ray", address="no-port-here"))


def test_other_cluster_than_the_connected_one_is_refused(ray_cluster: Any) -> None:
    """A reachable address that is not this process's Ray cluster is refused, not ignored."""
    import socket

    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        with pytest.raises(ExecutorError, match="already connected"):
            run_map(abs, [1], Executor("ray", address=f"127.0.0.1:{port}"))


def test_auto_without_a_cluster_is_one_line(
    ray_cluster: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`--address auto` outside a Ray process: no cluster found, or RAY_ADDRESS not answering."""
    executors = importlib.import_module("studkit.executors")
    monkeypatch.setattr(ray_cluster, "is_initialized", lambda: False)
    monkeypatch.setattr(executors, "_auto_address", lambda: None)
    with pytest.raises(ExecutorError, match=r"^--address auto: no running Ray cluster found"):
        run_map(abs, [1], Executor("ray", address="auto"))
    monkeypatch.undo()
    monkeypatch.setattr(ray_cluster, "is_initialized", lambda: False)
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:1")
    with pytest.raises(ExecutorError) as info:
        run_map(abs, [1], Executor("ray", address="auto"))
    assert str(info.value).startswith("cannot reach a Ray cluster at 127.0.0.1:1 from RAY_ADDRESS")


# --------------------------------------------------------------------------- URL inputs


def test_discover_url_follows_the_folder_rules(bags: Path) -> None:
    recs = discover([bags.as_uri()])
    assert [r.recording for r in recs] == list(RECORDINGS)
    assert [r.url for r in recs] == [
        f"{bags.as_uri()}/rec_a.bag",
        f"{bags.as_uri()}/rec_b",
        f"{bags.as_uri()}/sub/rec_c.bag",
    ]
    assert [r.reader for r in recs] == [ReaderKind.ROSBAG] * 3
    one = discover([f"{bags.as_uri()}/sub/rec_c.bag", f"{bags.as_uri()}/rec_b"])
    assert [(r.recording, r.display) for r in one] == [
        ("rec_b", f"{bags.as_uri()}/rec_b"),
        ("rec_c", f"{bags.as_uri()}/sub/rec_c.bag"),
    ]
    with pytest.raises(RecordingError, match="no such file or folder") as info:
        discover([f"{bags.as_uri()}/missing.bag"])
    assert info.value.path == f"{bags.as_uri()}/missing.bag"
    with pytest.raises(RecordingError, match=r"unknown recording type \.txt"):
        discover([f"{bags.as_uri()}/notes.txt"])


def test_profile_auto_choice_reads_a_url_input(tmp_path: Path) -> None:
    """A UCI file behind a URL: its column count (4) picks scitos-g5-4, as for a local file."""
    rng = np.random.default_rng(3)
    classes = ["Move-Forward", "Slight-Right-Turn", "Sharp-Right-Turn", "Slight-Left-Turn"]
    values = rng.uniform(0.4, 4.0, size=(400, 4)).astype(np.float32)
    path = tmp_path / "in" / "sensor_readings_4.data"
    write_uci(path, values, [classes[k % 4] for k in range(400)])
    out = tmp_path / "ds"
    result = CliRunner().invoke(cli, ["convert", path.as_uri(), "-o", str(out)])
    assert result.exit_code == 0, (result.output, result.exception)
    meta = studkit.load(str(out), view="1d").info
    assert meta["profile"]["name"] == "scitos-g5-4"
    assert [s["file"] for s in meta["sources"]] == [path.as_uri()]
    assert meta["sources"][0]["sha256"] == sha256(path)


def _check_url_dataset(got: ConvertResult, local_ds: ConvertResult, base: str, bags: Path) -> None:
    assert digests(got.path, "*.parquet") == digests(local_ds.path, "*.parquet")
    assert all_ids(got.path) == all_ids(local_ds.path)
    files = [s["file"] for s in got.meta["sources"]]
    assert files == [f"{base}/rec_a.bag", f"{base}/rec_b", f"{base}/sub/rec_c.bag"]
    shas = [s["sha256"] for s in got.meta["sources"]]
    assert shas[0] == shas[2] == sha256(bags / "rec_a.bag")
    assert shas == [s["sha256"] for s in local_ds.meta["sources"]]
    assert [s["bytes"] for s in got.meta["sources"]] == [
        s["bytes"] for s in local_ds.meta["sources"]
    ]


@pytest.mark.usefixtures("ray_cluster")
def test_file_url_on_ray_converts_like_the_local_path(
    bags: Path,
    p3dx: Profile,
    local_ds: ConvertResult,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)
    got = convert([bags.as_uri()], tmp_path / "ds", options(p3dx, executor="ray"))
    _check_url_dataset(got, local_ds, bags.as_uri(), bags)


@pytest.mark.usefixtures("ray_cluster")
def test_s3_prefix_converts_like_the_local_path(
    bags: Path,
    local_ds: ConvertResult,
    s3_endpoint: S3Endpoint,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setenv("SOURCE_DATE_EPOCH", EPOCH)
    fs = s3_endpoint.fs()
    fs.put(str(bags), f"{s3_endpoint.bucket}/in/bags", recursive=True)
    base = f"s3://{s3_endpoint.bucket}/in/bags"
    common = [
        "--instance-length", str(LENGTH), "--block-size", str(BLOCK),
        "--max-shard-rows", str(SHARD_ROWS),
    ]  # fmt: skip
    before = set(Path(tempfile.gettempdir()).glob("studkit-fetch-*"))
    runs: dict[str, ConvertResult] = {}
    for executor in ("local", "ray"):
        out = tmp_path / executor
        args = ["convert", f"{base}/", "-o", str(out), "--executor", executor, *common]
        result = CliRunner().invoke(cli, args)
        assert result.exit_code == 0, (result.output, result.exception)
        meta = studkit.load(str(out), view="1d").info
        runs[executor] = ConvertResult(out, meta, [])
        _check_url_dataset(runs[executor], local_ds, base, bags)
    assert digests(runs["ray"].path) == digests(runs["local"].path)
    assert set(Path(tempfile.gettempdir()).glob("studkit-fetch-*")) == before  # copies removed


def test_unreachable_s3_endpoint_is_one_line(
    bags: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("AWS_ENDPOINT_URL", "http://127.0.0.1:1")
    monkeypatch.setenv("AWS_ACCESS_KEY_ID", "testing")
    monkeypatch.setenv("AWS_SECRET_ACCESS_KEY", "testing")
    monkeypatch.setenv("AWS_MAX_ATTEMPTS", "1")
    pytest.importorskip("s3fs")
    import s3fs

    s3fs.S3FileSystem.clear_instance_cache()
    result = CliRunner().invoke(cli, ["convert", "s3://nowhere/bags", "-o", str(tmp_path / "d")])
    s3fs.S3FileSystem.clear_instance_cache()
    assert result.exit_code == 2, (result.output, result.exception)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "s3://nowhere/bags" in lines[0], result.stderr
    assert "cannot reach the storage endpoint" in lines[0]


# --------------------------------------------------------------------------- to_ray


def _rows(ds: Any) -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    from studkit.raydata import to_ray

    batches = list(to_ray(ds).iter_batches(batch_size=None, batch_format="numpy"))
    x = np.concatenate([b["x"] for b in batches])
    y = np.concatenate([b["y"] for b in batches])
    return x, y


@pytest.mark.usefixtures("ray_cluster")
@pytest.mark.parametrize(
    ("view", "kwargs"),
    [
        ("1d", {"length": 6}),
        ("2d", {"target": "both", "normalize": "paper"}),
        ("3d", {"length": 4, "size": (9, 20)}),
    ],
)
def test_to_ray_rows_equal_arrays(local_ds: ConvertResult, view: str, kwargs: Any) -> None:
    ds = studkit.load(str(local_ds.path), view=view, split="train", **kwargs)
    assert len(ds.info["splits"]["train"]["shards"]) > 1
    x, y = _rows(ds)
    want_x, want_y = ds.arrays()
    assert x.dtype == np.float32 and x.shape == (len(ds), *ds.x_shape)
    assert y.dtype == want_y.dtype and y.shape == want_y.shape
    np.testing.assert_array_equal(x, want_x)
    np.testing.assert_array_equal(y, want_y)
    if view == "1d":
        gx, gy = newest_1d(local_ds.path, "train", 6)
        np.testing.assert_array_equal(x, gx)
        np.testing.assert_array_equal(y, gy)


@pytest.mark.usefixtures("ray_cluster")
def test_to_ray_reads_a_remote_location(
    local_ds: ConvertResult, s3_endpoint: S3Endpoint, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A dataset on S3 (`load("s3://...")`) reads through its fsspec filesystem."""
    fs = s3_endpoint.fs()
    fs.put(str(local_ds.path), f"{s3_endpoint.bucket}/ds", recursive=True)
    want_x, want_y = newest_1d(local_ds.path, "validation", 12)
    moved = local_ds.path.with_name("moved-away")
    local_ds.path.rename(moved)  # prove the rows come from S3, not the local folder
    try:
        ds = studkit.load(f"s3://{s3_endpoint.bucket}/ds", view="1d", split="validation")
        assert isinstance(ds.path, Location)
        x, y = _rows(ds)
    finally:
        moved.rename(local_ds.path)
    np.testing.assert_array_equal(x, want_x)
    np.testing.assert_array_equal(y, want_y)

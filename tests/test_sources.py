"""Reading bags (`studkit.sources`): every layout and message variant against the ground truth."""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from groundtruth import (
    CMD_TOPIC,
    CORPUS_PLAN,
    SONAR_TOPIC,
    Corpus,
    Defects,
    Expected,
    expect,
    make_recording,
    rewrite_with_mcap_library,
    write_recording,
)
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from studkit.errors import RecordingError, UsageError
from studkit.profiles import Profile
from studkit.sources import Stream, TimeSource, discover, read_rosbag
from studkit.sources.bagwriter import BagFormat
from studkit.sources.base import ScanStatus
from studkit.sources.bulk import fast_read
from studkit.sources.rosbag import bag_kind, default_typestore, inspect_bag

NAMES = [plan[0] for plan in CORPUS_PLAN]
STATUS = {"point_count": ScanStatus.POINT_COUNT, "non_finite": ScanStatus.NON_FINITE}


def _read(
    corpus: Corpus, name: str, profile: Profile, ts: TimeSource = TimeSource.HEADER
) -> Stream:
    return read_rosbag(corpus.items[name].path, profile, recording=name, time_source=ts)


def _check_stream(stream: Stream, exp: Expected) -> None:
    assert stream.n_scans == exp.scans_read
    np.testing.assert_allclose(stream.scan_time, np.array(exp.scan_t_ns) / 1e9, rtol=0, atol=1e-9)
    want_status = [STATUS.get(r or "", ScanStatus.OK) for r in exp.scan_reason]
    np.testing.assert_array_equal(stream.scan_status, want_status)
    assert stream.ranges.dtype == np.float32
    np.testing.assert_array_equal(stream.ranges, exp.raw_ranges)
    np.testing.assert_allclose(
        stream.cmd_time, np.array(exp.good_cmd_t_ns) / 1e9, rtol=0, atol=1e-9
    )
    assert stream.commands_rejected == exp.commands_rejected
    assert stream.header_fallbacks == exp.header_fallbacks


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("ts", [TimeSource.HEADER, TimeSource.LOG])
def test_stream_equals_ground_truth(
    name: str, ts: TimeSource, corpus: Corpus, p3dx: Profile
) -> None:
    item = corpus.items[name]
    stream = _read(corpus, name, p3dx, ts)
    exp = expect(item.rec, time_source=ts.value)
    _check_stream(stream, exp)
    good = [c for c in item.rec.cmds if np.isfinite(c.linear) and np.isfinite(c.angular)]
    np.testing.assert_array_equal(stream.linear, np.array([c.linear for c in good], np.float32))
    np.testing.assert_array_equal(stream.angular, np.array([c.angular for c in good], np.float32))
    assert stream.info.kind == item.kind == bag_kind(item.path)
    assert stream.info.recording == name
    assert stream.info.messages == {
        SONAR_TOPIC: len(item.rec.scans),
        CMD_TOPIC: len(item.rec.cmds),
    }


def test_bag_kind(tmp_path: Path) -> None:
    assert bag_kind(Path("x.bag")) == "ros1"
    assert bag_kind(Path("x.db3")) == "ros2-sqlite3"
    assert bag_kind(Path("x.mcap")) == "ros2-mcap"


def test_other_topic_names(tmp_path: Path, p3dx: Profile) -> None:
    rec = make_recording("topics", 120, seed=31, defects=Defects(point_count=1))
    path = write_recording(
        rec, tmp_path / "topics", BagFormat.ROS2_MCAP, sonar_topic="/s", cmd_topic="/c/vel"
    )
    with pytest.raises(RecordingError, match=r"no sonar topic /RosAria/sonar .*/s \["):
        read_rosbag(path, p3dx, recording="topics")
    stream = read_rosbag(path, p3dx.with_topics(sonar="/s", cmd="/c/vel"), recording="topics")
    _check_stream(stream, expect(rec))
    assert stream.info.messages == {"/s": len(rec.scans), "/c/vel": len(rec.cmds)}


def test_missing_command_topic(tmp_path: Path, p3dx: Profile) -> None:
    rec = make_recording("nocmd", 60, seed=32)
    path = write_recording(rec, tmp_path / "nocmd.bag", BagFormat.ROS1, cmd_topic="/other")
    with pytest.raises(RecordingError) as err:
        read_rosbag(path, p3dx, recording="nocmd")
    assert err.value.path == str(path)
    assert "no command topic /RosAria/cmd_vel" in err.value.reason
    assert "--cmd-topic" in err.value.reason


def _set_qos(folder: Path) -> None:
    """Give metadata.yaml QoS entries the storage does not have: rosbags' folder reader then
    matches no connection and yields nothing (like the real rosbag2 talker recordings)."""
    meta = folder / "metadata.yaml"
    qos = (
        "offered_qos_profiles:\n      - history: keep_last\n        depth: 10\n"
        "        reliability: reliable\n        durability: volatile\n"
        "        deadline: {sec: 0, nsec: 0}\n        lifespan: {sec: 0, nsec: 0}\n"
        "        liveliness: automatic\n        liveliness_lease_duration: {sec: 0, nsec: 0}\n"
        "        avoid_ros_namespace_conventions: false"
    )
    text = meta.read_text("utf-8")
    assert text.count("offered_qos_profiles: []") == 2
    meta.write_text(text.replace("offered_qos_profiles: []", qos), "utf-8")


@pytest.mark.parametrize("fmt", [BagFormat.ROS2_MCAP, BagFormat.ROS2_SQLITE3])
def test_folder_reader_yielding_nothing_falls_back_to_storage(
    fmt: BagFormat, corpus: Corpus, p3dx: Profile, tmp_path: Path
) -> None:
    name = "mcap_pc" if fmt is BagFormat.ROS2_MCAP else "sqlite_pc"
    folder = tmp_path / name
    shutil.copytree(corpus.items[name].path, folder)
    _set_qos(folder)
    with AnyReader([folder]) as reader:
        assert sum(1 for _ in reader.messages()) == 0
    stream = read_rosbag(folder, p3dx, recording=name)
    _check_stream(stream, expect(corpus.items[name].rec))


def bump_promised(folder: Path, topic: str, extra: int) -> None:
    """Make metadata.yaml promise `extra` more messages on `topic` than were written."""
    meta = folder / "metadata.yaml"
    text = meta.read_text("utf-8")
    pattern = re.compile(
        r"(- message_count: )(\d+)(\n    topic_metadata:\n      name: " + re.escape(topic) + r"\n)"
    )
    text, n = pattern.subn(lambda m: f"{m[1]}{int(m[2]) + extra}{m[3]}", text)
    assert n == 1, text
    meta.write_text(text, "utf-8")


@pytest.mark.parametrize("fmt", [BagFormat.ROS2_MCAP, BagFormat.ROS2_SQLITE3])
def test_metadata_promising_more_is_refused(
    fmt: BagFormat, corpus: Corpus, p3dx: Profile, tmp_path: Path
) -> None:
    name = "mcap_pc" if fmt is BagFormat.ROS2_MCAP else "sqlite_pc"
    folder = tmp_path / name
    shutil.copytree(corpus.items[name].path, folder)
    bump_promised(folder, SONAR_TOPIC, 25)
    n = len(corpus.items[name].rec.scans)
    with pytest.raises(RecordingError) as err:
        read_rosbag(folder, p3dx, recording=name)
    assert f"{SONAR_TOPIC}: {n + 25} promised, {n} read" in err.value.reason


def test_inspect_bag(corpus: Corpus) -> None:
    for name in ("ros1_pc", "mcap_stamped", "sqlite_cloud2", "bare_db3"):
        item = corpus.items[name]
        summary = inspect_bag(item.path)
        counts = {t.topic: (t.msgtype, t.count) for t in summary.topics}
        sonar = "sensor_msgs/msg/PointCloud2" if item.pointcloud2 else "sensor_msgs/msg/PointCloud"
        cmd = (
            "geometry_msgs/msg/TwistStamped" if item.rec.stamped_cmd else "geometry_msgs/msg/Twist"
        )
        assert counts == {
            SONAR_TOPIC: (sonar, len(item.rec.scans)),
            CMD_TOPIC: (cmd, len(item.rec.cmds)),
        }
        logs = [s.log_ns for s in item.rec.scans] + [c.log_ns for c in item.rec.cmds]
        assert summary.start == pytest.approx(min(logs) / 1e9, abs=2e-9)
        assert summary.duration == pytest.approx((max(logs) - min(logs)) / 1e9, abs=2e-9)
        assert summary.kind == item.kind


# ---------------------------------------------------------------- discover


def _touch(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"")
    return path


def test_discover_walks_folders(tmp_path: Path) -> None:
    root = tmp_path / "in"
    _touch(root / "a.bag")
    _touch(root / "sub" / "b" / "metadata.yaml")
    _touch(root / "sub" / "b" / "b_0.mcap")  # inside a ROS2 folder: part of it, not its own
    _touch(root / "sub" / "c.mcap")
    _touch(root / "deeper" / "x" / "d.db3")
    _touch(root / ".hidden.bag")
    _touch(root / "notes.txt")
    found = discover([root])
    assert [(r.recording, r.path) for r in found] == [
        ("a", root / "a.bag"),
        ("deeper/x/d", root / "deeper" / "x" / "d.db3"),
        ("sub/b", root / "sub" / "b"),
        ("sub/c", root / "sub" / "c.mcap"),
    ]
    assert [r.recording for r in discover([root / "sub" / "b", root / "a.bag"])] == ["a", "b"]


def test_discover_refuses(tmp_path: Path) -> None:
    with pytest.raises(RecordingError, match="no such file"):
        discover([tmp_path / "missing.bag"])
    with pytest.raises(RecordingError, match=r"unknown recording type \.txt"):
        discover([_touch(tmp_path / "x.txt")])
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match="holds no recordings"):
        discover([tmp_path / "empty"])
    a, b = _touch(tmp_path / "d1" / "r.bag"), _touch(tmp_path / "d2" / "r.bag")
    with pytest.raises(UsageError, match="'r'"):
        discover([a, b])


def test_read_missing_file(tmp_path: Path, p3dx: Profile) -> None:
    with pytest.raises(RecordingError, match="no such file"):
        read_rosbag(tmp_path / "nope.bag", p3dx, recording="nope")


# ---------------------------------------------------------------- bulk raw reading


def _groups(reader: AnyReader) -> list[list[Connection]]:
    return [
        [c for c in reader.connections if c.topic == SONAR_TOPIC],
        [c for c in reader.connections if c.topic == CMD_TOPIC],
    ]


def _slow(reader: AnyReader, groups: list[list[Connection]]) -> list[tuple[list[bytes], list[int]]]:
    out: list[tuple[list[bytes], list[int]]] = [([], []) for _ in groups]
    which = {id(c): g for g, conns in enumerate(groups) for c in conns}
    for conn, ns, raw in reader.messages(connections=[c for g in groups for c in g]):
        out[which[id(conn)]][0].append(bytes(raw))
        out[which[id(conn)]][1].append(ns)
    return out


def _assert_fast_equals_slow(path: Path, *, fast_expected: bool = True) -> None:
    with AnyReader([path], default_typestore=default_typestore(path)) as reader:
        groups = _groups(reader)
        fast = fast_read(reader, groups)
        slow = _slow(reader, groups)
    if not fast_expected:
        assert fast is None
        return
    assert fast is not None, "the bulk reader fell back"
    assert [([bytes(r) for r in raws], logs) for raws, logs in fast] == slow
    assert all(len(raws) for raws, _ in slow)


@pytest.mark.parametrize("name", NAMES)
def test_bulk_reader_equals_rosbags_messages(name: str, corpus: Corpus) -> None:
    item = corpus.items[name]
    _assert_fast_equals_slow(item.path, fast_expected=item.kind != "ros2-sqlite3")


def _rewrite_ros1(src: Path, dst: Path, compression: str | None, threshold: int) -> Path:
    """Copy a ROS1 bag message by message into small (optionally compressed) chunks."""
    store = get_typestore(Stores.ROS1_NOETIC)
    writer = Writer1(dst)
    if compression:
        writer.set_compression(Writer1.CompressionFormat[compression])
    writer.chunk_threshold = threshold
    with AnyReader([src]) as reader, writer:
        conns = {
            c.id: writer.add_connection(c.topic, c.msgtype, typestore=store)
            for c in reader.connections
        }
        for conn, ns, raw in reader.messages():
            writer.write(conns[conn.id], ns, raw)
    return dst


@pytest.mark.parametrize("compression", [None, "BZ2", "LZ4"])
def test_bulk_reader_ros1_many_chunks(
    compression: str | None, corpus: Corpus, p3dx: Profile, tmp_path: Path
) -> None:
    item = corpus.items["ros1_stamped"]
    bag = _rewrite_ros1(item.path, tmp_path / "chunks.bag", compression, threshold=3000)
    with AnyReader([bag]) as reader:
        owner: Any = reader.connections[0].owner
        assert len(owner.chunks) > 20
    _assert_fast_equals_slow(bag)
    stream = read_rosbag(bag, p3dx, recording="chunks")
    _check_stream(stream, expect(item.rec))


@pytest.mark.parametrize("storage", [False, True])
def test_bulk_reader_mcap_many_chunks(storage: bool, p3dx: Profile, tmp_path: Path) -> None:
    """Over 1 MiB of messages: the mcap writer starts a new chunk (zstd with `storage`)."""
    rec = make_recording("big", 4600, seed=33, defects=Defects(point_count=2, zero_stamps=2))
    path = tmp_path / "big"
    write_recording(rec, path, BagFormat.ROS2_MCAP)
    if storage:
        with AnyReader([path]) as reader:
            raws = _slow(reader, _groups(reader))
        path = tmp_path / "big-zstd"
        store = get_typestore(Stores.ROS2_HUMBLE)
        writer = Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        with writer:
            conns = [
                writer.add_connection(SONAR_TOPIC, "sensor_msgs/msg/PointCloud", typestore=store),
                writer.add_connection(CMD_TOPIC, "geometry_msgs/msg/Twist", typestore=store),
            ]
            items = sorted(
                (ns, g, raw)
                for g, (rs, ns_list) in enumerate(raws)
                for raw, ns in zip(rs, ns_list, strict=True)
            )
            for ns, g, raw in items:
                writer.write(conns[g], ns, raw)
    with AnyReader([path]) as reader:
        folder_reader: Any = reader.connections[0].owner
        storages = folder_reader.storages
        assert len(storages[0].chunks) >= 2
        assert {c.compression for c in storages[0].chunks} == ({"zstd"} if storage else {""})
    _assert_fast_equals_slow(path)
    _check_stream(read_rosbag(path, p3dx, recording="big"), expect(rec))


def test_bulk_reader_follows_rosbags_connection_matching(corpus: Corpus, tmp_path: Path) -> None:
    """A folder whose metadata QoS matches no storage connection: rosbags yields nothing, and so
    does the bulk reader (the caller then reads the storage file)."""
    folder = tmp_path / "qos"
    shutil.copytree(corpus.items["mcap_pc"].path, folder)
    _set_qos(folder)
    with AnyReader([folder]) as reader:
        groups = _groups(reader)
        fast = fast_read(reader, groups)
        assert fast is not None
        assert fast == [([], []), ([], [])] == _slow(reader, groups)


def test_bag_without_definitions_uses_default_types(
    corpus: Corpus, p3dx: Profile, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib
    import sqlite3

    rosbag = importlib.import_module("studkit.sources.rosbag")

    built: list[Path] = []

    def counting(path: Path) -> Any:
        built.append(path)
        return default_typestore(path)

    monkeypatch.setattr(rosbag, "default_typestore", counting)
    item = corpus.items["bare_db3"]
    read_rosbag(item.path, p3dx, recording="bare_db3")
    assert built == []  # the bag has its definitions: no default typestore is built
    bare = tmp_path / "nodefs.db3"
    shutil.copyfile(item.path, bare)
    with sqlite3.connect(bare) as db:
        db.execute("DELETE FROM message_definitions")
    stream = read_rosbag(bare, p3dx, recording="nodefs")
    assert built == [bare]
    _check_stream(stream, expect(item.rec))


@pytest.mark.parametrize("index", ["all", "none"])
def test_mcap_from_the_mcap_library(
    index: str, corpus: Corpus, p3dx: Profile, tmp_path: Path
) -> None:
    """Chunks with message indexes take the bulk path; an unindexed file is read by rosbags'
    scan; both give the ground truth."""
    item = corpus.items["bare_mcap"]
    bare = rewrite_with_mcap_library(item.path, tmp_path / "lib.mcap", index, chunk_size=8192)
    _assert_fast_equals_slow(bare, fast_expected=index == "all")
    _check_stream(read_rosbag(bare, p3dx, recording="lib"), expect(item.rec))


def test_mcap_summary_promising_more_is_refused(
    corpus: Corpus, p3dx: Profile, tmp_path: Path
) -> None:
    """Chunk indexes without message indexes: rosbags yields no message although the summary
    counts them all; refused with the counts, not converted as an empty recording."""
    item = corpus.items["bare_mcap"]
    bare = rewrite_with_mcap_library(item.path, tmp_path / "lib.mcap", "chunk", chunk_size=8192)
    n = len(item.rec.scans)
    with pytest.raises(RecordingError) as err:
        read_rosbag(bare, p3dx, recording="lib")
    assert err.value.reason.startswith("the bag's summary promises messages")
    assert f"{SONAR_TOPIC}: {n} promised, 0 read" in err.value.reason

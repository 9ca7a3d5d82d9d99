"""The numpy decoders (`studkit.sources.decode`) give what rosbags' own deserializer gives.

Random PointCloud and Twist messages (varying frame_id lengths, so CDR alignment varies, varying
point counts, channels, NaN and inf) are serialized with rosbags' typestores (ROS1 and CDR),
decoded both ways and compared value by value.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from groundtruth import N_SENSORS, Defects, expect, make_recording
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from studkit.profiles import Profile
from studkit.sources import read_rosbag
from studkit.sources.base import ScanStatus
from studkit.sources.decode import decode_pointcloud, decode_twist

ENCODINGS = ["ros1", "cdr"]
PC = "sensor_msgs/msg/PointCloud"
TWIST = "geometry_msgs/msg/Twist"


def _store(enc: str) -> Any:
    return get_typestore(Stores.ROS1_NOETIC if enc == "ros1" else Stores.ROS2_HUMBLE)


def _serialize(store: Any, enc: str, msg: Any, typename: str) -> bytes:
    fn = store.serialize_ros1 if enc == "ros1" else store.serialize_cdr
    return bytes(fn(msg, typename))


def _deserialize(store: Any, enc: str, raw: bytes, typename: str) -> Any:
    fn = store.deserialize_ros1 if enc == "ros1" else store.deserialize_cdr
    return fn(raw, typename)


def _header(store: Any, rng: np.random.Generator, seq: int, frame_len: int | None = None) -> Any:
    size = int(rng.integers(0, 13)) if frame_len is None else frame_len
    frame = "".join(chr(c) for c in rng.integers(97, 123, size=size))
    stamp = store.types["builtin_interfaces/msg/Time"](
        sec=int(rng.integers(0, 2**31 - 1)), nanosec=int(rng.integers(0, 10**9))
    )
    header = store.types["std_msgs/msg/Header"]
    if "seq" in header.__dataclass_fields__:
        return header(seq=seq, stamp=stamp, frame_id=frame)
    return header(stamp=stamp, frame_id=frame)


def _value(rng: np.random.Generator) -> float:
    u = rng.random()
    if u < 0.03:
        return float(("nan", "inf", "-inf")[int(rng.integers(0, 3))])
    return float(np.float32(rng.uniform(-6.0, 6.0)))


def random_pointclouds(
    enc: str, count: int, seed: int, *, channels: bool = True, uniform: bool = False
) -> tuple[list[bytes], list[Any]]:
    """Serialized random PointClouds and the messages themselves."""
    store = _store(enc)
    rng = np.random.default_rng(seed)
    p32 = store.types["geometry_msgs/msg/Point32"]
    chan = store.types["sensor_msgs/msg/ChannelFloat32"]
    raws, msgs = [], []
    for i in range(count):
        n = N_SENSORS if uniform else int(rng.choice([0, 1, 15, 16, 16, 16, 16, 17, 40]))
        points = [p32(x=_value(rng), y=_value(rng), z=_value(rng)) for _ in range(n)]
        chans = [
            chan(name="ch" * int(rng.integers(0, 4)), values=rng.random(n).astype(np.float32))
            for _ in range(int(rng.integers(0, 3)) if channels else 0)
        ]
        header = _header(store, rng, i, 9 if uniform else None)
        msg = store.types[PC](header=header, points=points, channels=chans)
        raws.append(_serialize(store, enc, msg, PC))
        msgs.append(msg)
    return raws, msgs


def _expected_cloud(msg: Any) -> tuple[np.ndarray[Any, Any], int, float]:
    """Distances, status and stamp of one deserialized PointCloud, by SPEC.md section 2."""
    d = np.full(N_SENSORS, np.nan, dtype=np.float32)
    if len(msg.points) != N_SENSORS:
        status = ScanStatus.POINT_COUNT
    else:
        xy = np.array([(p.x, p.y) for p in msg.points], dtype=np.float32).astype(np.float64)
        dist = np.sqrt(xy[:, 0] ** 2 + xy[:, 1] ** 2).astype(np.float32)
        status = ScanStatus.OK if np.isfinite(dist).all() else ScanStatus.NON_FINITE
        if status == ScanStatus.OK:
            d = dist
    stamp = float(Fraction(msg.header.stamp.sec) + Fraction(msg.header.stamp.nanosec, 10**9))
    return d, int(status), stamp


@pytest.mark.parametrize("enc", ENCODINGS)
@pytest.mark.parametrize("as_view", [False, True])
@pytest.mark.parametrize("uniform", [False, True])
def test_pointcloud_decoder_equals_deserializer(enc: str, as_view: bool, uniform: bool) -> None:
    """Mixed layouts (gathered byte by byte) and one layout for all (copied as rows)."""
    raws, _ = random_pointclouds(
        enc, 400, seed=1 if enc == "ros1" else 2, channels=not uniform, uniform=uniform
    )
    assert (len(set(map(len, raws))) == 1) == uniform
    store = _store(enc)
    inputs: list[Any] = [memoryview(r) for r in raws] if as_view else raws
    ranges, status, stamps = decode_pointcloud(inputs, n_points=N_SENSORS, cdr=enc == "cdr")
    assert ranges.shape == (len(raws), N_SENSORS)
    assert ranges.dtype == np.float32
    want = [_expected_cloud(_deserialize(store, enc, r, PC)) for r in raws]
    np.testing.assert_array_equal(status, [w[1] for w in want])
    np.testing.assert_array_equal(ranges, np.stack([w[0] for w in want]))
    np.testing.assert_allclose(stamps, [w[2] for w in want], rtol=1e-15, atol=0)
    kinds = set(status.tolist())
    assert kinds == {ScanStatus.OK, ScanStatus.NON_FINITE} | (
        set() if uniform else {ScanStatus.POINT_COUNT}
    )


@pytest.mark.parametrize("enc", ENCODINGS)
def test_pointcloud_z_is_not_a_distance(enc: str) -> None:
    """Only x and y enter Eq. 1: a NaN z leaves the scan usable."""
    store = _store(enc)
    p32 = store.types["geometry_msgs/msg/Point32"]
    pts = [p32(x=1.0 + i, y=0.5, z=float("nan")) for i in range(N_SENSORS)]
    msg = store.types[PC](
        header=_header(store, np.random.default_rng(0), 0), points=pts, channels=[]
    )
    ranges, status, _ = decode_pointcloud(
        [_serialize(store, enc, msg, PC)], n_points=N_SENSORS, cdr=enc == "cdr"
    )
    assert status.tolist() == [ScanStatus.OK]
    want = np.sqrt((1.0 + np.arange(16)) ** 2 + 0.25).astype(np.float32)
    np.testing.assert_array_equal(ranges[0], want)


@pytest.mark.parametrize("enc", ENCODINGS)
def test_truncated_pointcloud_is_malformed(enc: str) -> None:
    """Cut anywhere before the last point's end (no channels follow: only their count, 4 bytes)."""
    raws, msgs = random_pointclouds(enc, 60, seed=5, channels=False)
    full = [r for r, m in zip(raws, msgs, strict=True) if len(m.points) == N_SENSORS]
    rng = np.random.default_rng(6)
    cut = [r[: int(rng.integers(0, len(r) - 4))] for r in full]
    ranges, status, _ = decode_pointcloud([*cut, full[0]], n_points=N_SENSORS, cdr=enc == "cdr")
    assert status[:-1].tolist() == [ScanStatus.MALFORMED] * len(cut)
    assert np.isnan(ranges[:-1]).all()
    assert status[-1] != ScanStatus.MALFORMED  # a good message after bad ones still decodes
    for r in cut:
        with pytest.raises(Exception):  # noqa: B017 - rosbags raises several kinds
            _deserialize(_store(enc), enc, r, PC)


def test_empty_inputs() -> None:
    ranges, status, stamps = decode_pointcloud([], n_points=N_SENSORS, cdr=True)
    assert ranges.shape == (0, N_SENSORS) and status.shape == (0,) and stamps.shape == (0,)
    lin, ang, st = decode_twist([], cdr=False)
    assert lin.shape == ang.shape == st.shape == (0,)


def random_twists(enc: str, count: int, seed: int) -> list[bytes]:
    store = _store(enc)
    rng = np.random.default_rng(seed)
    vec = store.types["geometry_msgs/msg/Vector3"]

    def v() -> Any:
        vals = rng.normal(0, 3, 3)
        if rng.random() < 0.05:
            vals[int(rng.integers(0, 3))] = np.nan
        if rng.random() < 0.02:
            vals[0] = 1e300  # overflows float32
        return vec(x=float(vals[0]), y=float(vals[1]), z=float(vals[2]))

    return [
        _serialize(store, enc, store.types[TWIST](linear=v(), angular=v()), TWIST)
        for _ in range(count)
    ]


@pytest.mark.parametrize("enc", ENCODINGS)
def test_twist_decoder_equals_deserializer(enc: str) -> None:
    raws = random_twists(enc, 500, seed=3)
    assert len(set(map(len, raws))) == 1  # the row-copy path
    store = _store(enc)
    with np.errstate(over="ignore"):
        linear, angular, status = decode_twist(raws, cdr=enc == "cdr")
        msgs = [_deserialize(store, enc, r, TWIST) for r in raws]
        want_lin = np.array([m.linear.x for m in msgs], dtype=np.float64).astype(np.float32)
        want_ang = np.array([m.angular.z for m in msgs], dtype=np.float64).astype(np.float32)
    assert status.tolist() == [ScanStatus.OK] * len(raws)
    np.testing.assert_array_equal(linear, want_lin)
    np.testing.assert_array_equal(angular, want_ang)
    assert np.isnan(want_ang).any() or np.isnan(want_lin).any()
    short = decode_twist([r[:-1] for r in raws[:3]], cdr=enc == "cdr")[2]
    assert short.tolist() == [ScanStatus.MALFORMED] * 3
    with np.errstate(over="ignore"):  # mixed lengths: the byte-by-byte path
        lin, ang, st = decode_twist([*raws[:50], raws[50][:20], *raws[51:60]], cdr=enc == "cdr")
    keep = [*range(50), *range(51, 60)]
    np.testing.assert_array_equal(lin[keep], want_lin[keep])
    np.testing.assert_array_equal(ang[keep], want_ang[keep])
    assert st[50] == ScanStatus.MALFORMED and np.isnan(lin[50])


def test_big_endian_cdr_bag_is_read(tmp_path: Path, p3dx: Profile) -> None:
    rec = make_recording("be", 80, seed=41, defects=Defects())
    store = _store("cdr")
    p32 = store.types["geometry_msgs/msg/Point32"]
    vec = store.types["geometry_msgs/msg/Vector3"]
    path = tmp_path / "be"
    with Writer2(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        sonar = writer.add_connection("/RosAria/sonar", PC, typestore=store)
        cmd = writer.add_connection("/RosAria/cmd_vel", TWIST, typestore=store)
        items: list[tuple[int, Any, bytes]] = []
        for s in rec.scans:
            stamp = store.types["builtin_interfaces/msg/Time"](
                sec=s.stamp_ns // 10**9, nanosec=s.stamp_ns % 10**9
            )
            msg = store.types[PC](
                header=store.types["std_msgs/msg/Header"](stamp=stamp, frame_id="b"),
                points=[p32(x=float(x), y=float(y), z=0.0) for x, y in s.points],
                channels=[],
            )
            items.append(
                (s.log_ns, sonar, bytes(store.serialize_cdr(msg, PC, little_endian=False)))
            )
        for c in rec.cmds:
            tw = store.types[TWIST](
                linear=vec(x=c.linear, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=c.angular)
            )
            items.append(
                (c.log_ns, cmd, bytes(store.serialize_cdr(tw, TWIST, little_endian=False)))
            )
        for ns, conn, raw in sorted(items, key=lambda it: it[0]):
            writer.write(conn, ns, raw)
    stream = read_rosbag(path, p3dx, recording="be")
    exp = expect(rec)
    np.testing.assert_array_equal(stream.ranges, exp.raw_ranges)
    np.testing.assert_array_equal(
        stream.angular, np.array([c.angular for c in rec.cmds], np.float32)
    )

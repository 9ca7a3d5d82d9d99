"""Samples -> segments -> instances (`studkit.instances`) and splits (`studkit.splits`)."""

from __future__ import annotations

import hashlib
from collections import Counter

import numpy as np
import pytest
from groundtruth import ALL_DEFECTS, SPLIT_NAMES, Expected, block_split, expect, make_recording

from studkit.errors import UsageError
from studkit.instances import Instances, default_max_gap, make_instances, segment_ids
from studkit.samples import Samples
from studkit.splits import DROPPED, SplitMethod, SplitSettings, assign_splits


def samples_of(exp: Expected) -> Samples:
    """Samples exactly as the ground truth says they are."""
    return Samples(
        recording=exp.recording,
        t=exp.t,
        ranges=exp.ranges,
        linear=exp.linear,
        angular=exp.angular,
        sync_bias=exp.bias,
        scan_index=np.array(exp.scan_index, dtype=np.int64),
    )


def instances_of(exp: Expected, length: int = 48, stride: int = 1) -> Instances:
    samples = samples_of(exp)
    return make_instances(samples, segment_ids(samples, 0.15), length=length, stride=stride)


@pytest.fixture(scope="module")
def exps() -> list[Expected]:
    return [
        expect(make_recording(f"rec{i}", 400, seed=50 + i, defects=ALL_DEFECTS)) for i in range(4)
    ]


def test_default_max_gap() -> None:
    assert default_max_gap(10.0) == pytest.approx(0.15)


def test_segments_and_instances_equal_ground_truth(exps: list[Expected]) -> None:
    for exp in exps:
        samples = samples_of(exp)
        segs = segment_ids(samples, 0.15)
        np.testing.assert_array_equal(segs, exp.segment)
        inst = make_instances(samples, segs, length=48, stride=1)
        np.testing.assert_array_equal(inst.end, exp.ends)
        np.testing.assert_array_equal(inst.segment, exp.inst_segment)
        assert inst.ids == exp.ids
        assert len(set(inst.ids)) == len(inst)
        np.testing.assert_array_equal(inst.window()[:, 0], np.array(exp.ends) - 47)
        np.testing.assert_array_equal(inst.window()[:, -1], exp.ends)


@pytest.mark.parametrize(
    ("m", "length", "stride"),
    [
        (47, 48, 1),
        (48, 48, 1),
        (49, 48, 1),
        (100, 48, 1),
        (100, 48, 5),
        (100, 48, 53),
        (100, 48, 52),
        (30, 12, 7),
        (12, 12, 3),
    ],
)
def test_instance_count_formula(m: int, length: int, stride: int) -> None:
    t = 100.0 + 0.1 * np.arange(m, dtype=np.float64)
    samples = Samples(
        "r",
        t,
        np.ones((m, 16), np.float32),
        np.zeros(m, np.float32),
        np.zeros(m, np.float32),
        np.zeros(m, np.float32),
        np.arange(m, dtype=np.int64),
    )
    inst = make_instances(samples, segment_ids(samples, 0.15), length=length, stride=stride)
    want = (m - length) // stride + 1 if m >= length else 0
    assert len(inst) == want
    assert inst.end.tolist() == [length - 1 + k * stride for k in range(want)]


def test_gap_and_rejected_scan_break_segments() -> None:
    t = np.array([0.0, 0.1, 0.2, 0.5, 0.6, 0.7, 0.8])
    scan_index = np.array([0, 1, 2, 3, 4, 6, 7])  # scan 5 was rejected
    samples = Samples(
        "r", t, np.ones((7, 16), np.float32), *(np.zeros(7, np.float32),) * 3, scan_index
    )
    assert segment_ids(samples, 0.15).tolist() == [0, 0, 0, 1, 1, 2, 2]
    assert segment_ids(samples, 0.5).tolist() == [0, 0, 0, 0, 0, 1, 1]


# ---------------------------------------------------------------- block split


def test_block_split_equals_spec(exps: list[Expected]) -> None:
    insts = [instances_of(e) for e in exps]
    for seed, block in [(0, 60), (1, 60), (7, 100), (3, 1)]:
        labels = assign_splits(insts, SplitSettings(seed=seed, block_size=block))
        for exp, lab in zip(exps, labels, strict=True):
            want = block_split(exp, seed=seed, block_size=block)
            code = {s: i for i, s in enumerate(SPLIT_NAMES)}
            assert lab.tolist() == [
                DROPPED if want[e] is None else code[want[e] or ""] for e in exp.ends
            ]


def test_block_hash_is_sha256_of_seed_recording_segment_block() -> None:
    """SPEC.md's block draw: sha256 of '{seed}/{recording}/{segment}/{block}', 8 bytes / 2^64."""
    n = 200
    t = 100.0 + 0.1 * np.arange(n, dtype=np.float64)
    s = Samples(
        "walk/a",
        t,
        np.ones((n, 16), np.float32),
        *(np.zeros(n, np.float32),) * 3,
        np.arange(n, dtype=np.int64),
    )
    inst = make_instances(s, segment_ids(s, 0.15), length=10, stride=1)
    lab = assign_splits([inst], SplitSettings(seed=42, block_size=200, ratios=(0.5, 0.25, 0.25)))[0]
    u = int.from_bytes(hashlib.sha256(b"42/walk/a/0/0").digest()[:8], "big") / 2**64
    want = 0 if u < 0.5 else 1 if u < 0.75 else 2
    assert set(lab.tolist()) == {want}


def test_block_split_no_sample_in_two_splits(exps: list[Expected]) -> None:
    insts = [instances_of(e) for e in exps]
    labels = assign_splits(insts, SplitSettings(seed=2, block_size=60))
    dropped = 0
    for inst, lab in zip(insts, labels, strict=True):
        owner: dict[int, int] = {}
        for w, code in zip(inst.window(), lab.tolist(), strict=True):
            if code == DROPPED:
                dropped += 1
                continue
            for k in w.tolist():
                assert owner.setdefault(k, code) == code
    assert dropped > 0
    assert {c for lab in labels for c in lab.tolist()} == {DROPPED, 0, 1, 2}


def test_split_settings_are_checked() -> None:
    with pytest.raises(UsageError, match="sum to 1"):
        SplitSettings(ratios=(0.5, 0.1, 0.1))
    with pytest.raises(UsageError, match="non-negative"):
        SplitSettings(ratios=(1.2, -0.1, -0.1))
    with pytest.raises(UsageError, match="block-size"):
        SplitSettings(block_size=0)


# ---------------------------------------------------------------- recording and random splits


def _named(n: int, k: int) -> list[Instances]:
    return [
        Instances(f"r{i}", np.arange(47, 47 + k, dtype=np.int64), np.zeros(k, np.int32), 48, 1)
        for i in range(n)
    ]


def test_recording_split() -> None:
    insts = _named(10, 5)
    seen = set()
    for seed in range(5):
        settings = SplitSettings(method=SplitMethod.RECORDING, seed=seed)
        labels = assign_splits(insts, settings)
        assert [lab.tolist() for lab in labels] == [
            lab.tolist() for lab in assign_splits(insts, settings)
        ]
        assert all(len(set(lab.tolist())) == 1 for lab in labels)
        assert Counter(int(lab[0]) for lab in labels) == {0: 8, 1: 1, 2: 1}
        seen.add(tuple(int(lab[0]) for lab in labels))
    assert len(seen) > 1
    # The assignment of a recording does not depend on the order the recordings come in.
    settings = SplitSettings(method=SplitMethod.RECORDING, seed=1)
    fwd = {
        i.recording: int(lab[0])
        for i, lab in zip(insts, assign_splits(insts, settings), strict=True)
    }
    rev = list(reversed(insts))
    back = {
        i.recording: int(lab[0]) for i, lab in zip(rev, assign_splits(rev, settings), strict=True)
    }
    assert fwd == back


def test_random_split() -> None:
    insts = _named(3, 100)
    runs = [
        assign_splits(insts, SplitSettings(method=SplitMethod.RANDOM, seed=s)) for s in (4, 4, 5)
    ]
    flat = [np.concatenate(r) for r in runs]
    assert flat[0].tolist() == flat[1].tolist()
    assert flat[0].tolist() != flat[2].tolist()
    for f in flat:
        assert Counter(f.tolist()) == {0: 240, 1: 30, 2: 30}
    # Overlapping windows do leak between splits under `random` (the paper's protocol).
    assert len(set(flat[0][:10].tolist())) > 1

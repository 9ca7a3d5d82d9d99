"""The 1-D / 2-D / 3-D views against images built independently here (np.repeat, loops, slices)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from studkit.errors import UsageError
from studkit.views import Normalize, View, ViewSpec, resize_indices

F32 = npt.NDArray[np.float32]


def truth(b: int = 3, t: int = 48, n: int = 16) -> F32:
    """ranges[i, k, s] = 10000 i + 100 k + s: every value says which (instance, time, sensor)."""
    i, k, s = np.meshgrid(np.arange(b), np.arange(t), np.arange(n), indexing="ij")
    return (10000 * i + 100 * k + s).astype(np.float32)


def paper_resize(
    img: npt.NDArray[Any], rep_r: int, rep_c: int, rows: slice, cols: slice
) -> tuple[npt.NDArray[Any], tuple[int, ...]]:
    """Element-wise repeat of rows and columns, then the given crop (the paper's recipe)."""
    big = np.repeat(np.repeat(img, rep_r, axis=0), rep_c, axis=1)
    return big[rows, cols], big.shape


def test_resize_crop_numbers_for_stud() -> None:
    img = truth(1)[0, 36:]  # (12, 16)
    expected, big_shape = paper_resize(img, 6, 13, slice(3, 69), slice(4, 204))
    assert big_shape == (72, 208)
    assert expected.shape == (66, 200)
    rows, cols = resize_indices(12, 16, (66, 200))
    np.testing.assert_array_equal(rows, np.repeat(np.arange(12), 6)[3:69])
    np.testing.assert_array_equal(cols, np.repeat(np.arange(16), 13)[4:204])
    # the first output row is input row 0 (repeated rows 3, 4, 5 of 0..5), the last row 11
    assert rows[0] == 0 and rows[2] == 0 and rows[3] == 1 and rows[-1] == 11
    # the first output column is input column 0 (repeated columns 4..12 of 0..12)
    assert cols[0] == 0 and cols[8] == 0 and cols[9] == 1 and cols[-1] == 15


def test_1d_newest_samples_time_major() -> None:
    r = truth()
    x = ViewSpec.create("1d").apply(r)
    assert x.shape == (3, 12 * 16) and x.dtype == np.float32
    for b in range(3):
        for k in range(12):
            for s in range(16):
                assert x[b, k * 16 + s] == 10000 * b + 100 * (36 + k) + s


def test_1d_length_override_and_auto_size() -> None:
    r = truth()
    x = ViewSpec.create("1d", length=48, size="auto").apply(r)
    assert x.shape == (3, 48 * 16)
    np.testing.assert_array_equal(x[1], r[1].reshape(-1))
    assert not np.shares_memory(x, r)


def test_2d_raw() -> None:
    r = truth()
    x = ViewSpec.create("2d", size=None).apply(r)
    assert x.shape == (3, 1, 12, 16)
    for b in range(3):
        np.testing.assert_array_equal(x[b, 0], r[b, 36:48])
    assert x[2, 0, 0, 5] == 20000 + 3600 + 5  # oldest row of the newest 12 = sample 36
    assert not np.shares_memory(x, r)


def test_2d_resized_like_the_paper() -> None:
    r = truth()
    x = ViewSpec.create("2d").apply(r)
    assert x.shape == (3, 1, 66, 200)
    for b in range(3):
        expected, _ = paper_resize(r[b, 36:], 6, 13, slice(3, 69), slice(4, 204))
        np.testing.assert_array_equal(x[b, 0], expected)


def test_3d_channels_oldest_first() -> None:
    r = truth()
    raw = ViewSpec.create("3d", size=None).apply(r)
    assert raw.shape == (3, 3, 12, 16)
    for c in range(3):
        np.testing.assert_array_equal(raw[:, c], r[:, 12 + 12 * c : 24 + 12 * c])
    x = ViewSpec.create("3d").apply(r)
    assert x.shape == (3, 3, 66, 200)
    for b in range(3):
        for c in range(3):
            img = r[b, 12 + 12 * c : 24 + 12 * c]
            expected, _ = paper_resize(img, 6, 13, slice(3, 69), slice(4, 204))
            np.testing.assert_array_equal(x[b, c], expected)


@pytest.mark.parametrize(
    ("n", "rep_c", "cols"),
    [
        (24, 9, slice(8, 208)),  # 24 * 9 = 216, excess 16, start 8
        (4, 50, slice(0, 200)),  # 4 * 50 = 200, no excess
        (7, 29, slice(1, 201)),  # 7 * 29 = 203, excess 3, start floor(1.5) = 1
    ],
)
def test_other_sensor_counts(n: int, rep_c: int, cols: slice) -> None:
    r = truth(2, 48, n)
    x = ViewSpec.create("3d").apply(r)
    assert x.shape == (2, 3, 66, 200)
    for b in range(2):
        for c in range(3):
            img = r[b, 12 + 12 * c : 24 + 12 * c]
            expected, big = paper_resize(img, 6, rep_c, slice(3, 69), cols)
            assert big[1] == n * rep_c
            np.testing.assert_array_equal(x[b, c], expected)
    flat = ViewSpec.create("1d").apply(r)
    assert flat.shape == (2, 12 * n)


def test_target_smaller_than_image_only_crops() -> None:
    r = truth(2)
    x = ViewSpec.create("2d", size=(5, 10)).apply(r)
    # rep = max(1, ceil(5 / 12)) = 1: crop rows (12 - 5) // 2 = 3 -> 3:8, cols (16 - 10) // 2 = 3
    for b in range(2):
        np.testing.assert_array_equal(x[b, 0], r[b, 36:][3:8, 3:13])


def test_length_override_2d() -> None:
    r = truth(2)
    x = ViewSpec.create("2d", length=8).apply(r)
    # ceil(66 / 8) = 9 -> 72 rows, excess 6, start 3
    for b in range(2):
        expected, _ = paper_resize(r[b, 40:], 9, 13, slice(3, 69), slice(4, 204))
        np.testing.assert_array_equal(x[b, 0], expected)


def test_other_instance_length_reads_the_newest() -> None:
    r = truth(2, 40, 16)
    x = ViewSpec.create("3d", size=None).apply(r)
    np.testing.assert_array_equal(x[:, 0], r[:, 4:16])
    np.testing.assert_array_equal(x[:, 2], r[:, 28:40])


def test_paper_normalisation() -> None:
    r = truth(2) / np.float32(10000.0)
    raw = ViewSpec.create("2d", size=None, normalize="paper").apply(r)
    np.testing.assert_allclose(raw[:, 0], (r[:, 36:].astype(np.float64) - 2.5) / 5, rtol=1e-6)
    x = ViewSpec.create("2d", normalize=Normalize.PAPER).apply(r)
    for b in range(2):
        norm = (r[b, 36:].astype(np.float64) - 2.5) / 5
        expected, _ = paper_resize(norm, 6, 13, slice(3, 69), slice(4, 204))
        np.testing.assert_allclose(x[b, 0], expected, rtol=1e-6, atol=1e-7)


def test_standard_normalisation_per_sensor() -> None:
    n = 4
    r = truth(2, 48, n)
    mean = (1.0, 2.0, 3.0, 4.0)
    std = (2.0, 0.5, 0.0, 4.0)  # sensor 2 is constant in train: only centred
    x = ViewSpec.create("1d", normalize="standard", mean=mean, std=std).apply(r)
    for b in range(2):
        for k in range(12):
            for s in range(n):
                value = float(r[b, 36 + k, s])
                want = (value - mean[s]) / (std[s] if std[s] > 0 else 1.0)
                assert x[b, k * n + s] == pytest.approx(want, rel=1e-6)
    img = ViewSpec.create("3d", normalize="standard", mean=mean, std=std).apply(r)
    safe = np.array([2.0, 0.5, 1.0, 4.0])
    norm = (r[1, 36:48].astype(np.float64) - np.array(mean)) / safe
    expected, _ = paper_resize(norm, 6, 50, slice(3, 69), slice(0, 200))
    np.testing.assert_allclose(img[1, 2], expected, rtol=1e-6)


def test_standard_needs_matching_statistics() -> None:
    with pytest.raises(UsageError, match="mean and std"):
        ViewSpec.create("2d", normalize="standard")
    spec = ViewSpec.create("2d", normalize="standard", mean=(0.0,) * 3, std=(1.0,) * 3)
    with pytest.raises(UsageError, match="3 sensors"):
        spec.apply(truth(1))


def test_float64_input_gives_float32() -> None:
    x = ViewSpec.create("2d", size=None).apply(truth(1).astype(np.float64))
    assert x.dtype == np.float32


def test_too_long_length_is_refused() -> None:
    spec = ViewSpec.create("3d", length=17)
    with pytest.raises(UsageError, match=r"3 x 17 = 51 samples.*only 48"):
        spec.apply(truth(1))
    with pytest.raises(UsageError, match="51"):
        spec.check_instance_length(48)
    ViewSpec.create("3d", length=16).check_instance_length(48)
    with pytest.raises(UsageError, match="at least 1"):
        ViewSpec.create("1d", length=0)


def test_bad_arguments() -> None:
    with pytest.raises(UsageError, match=r"unknown view '4d'.*'1d', '2d', '3d'"):
        ViewSpec.create("4d")
    with pytest.raises(UsageError, match="unknown normalize"):
        ViewSpec.create("2d", normalize="minmax")
    with pytest.raises(UsageError, match="1d view"):
        ViewSpec.create("1d", size=(66, 200))
    for bad in [(0, 10), (66, -1), (66, 200, 3), (6.5, 10)]:
        with pytest.raises(UsageError, match="size"):
            ViewSpec.create("2d", size=bad)  # type: ignore[arg-type]
    with pytest.raises(UsageError, match=r"\(B, T, n\)"):
        ViewSpec.create("2d").apply(np.zeros((48, 16), np.float32))


def test_spec_shapes() -> None:
    assert ViewSpec.create("1d").item_shape(16) == (192,)
    assert ViewSpec.create("2d").item_shape(16) == (1, 66, 200)
    assert ViewSpec.create("3d", size=None).item_shape(24) == (3, 12, 24)
    assert ViewSpec.create(View.THREE_D).samples == 36
    assert ViewSpec.create("2d", size=(66, 200)).size == (66, 200)

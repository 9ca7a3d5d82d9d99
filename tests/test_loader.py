"""`studkit.load` on datasets whose every value says where it came from.

Most datasets here are written directly (Parquet + dataset.json) so that ranges[g, t, s] encodes
(instance g, time t, sensor s) and the labels encode g and t; one is converted from ROS bags
with known echo distances. Expected values always come from that ground truth, never from the
code under test.
"""

from __future__ import annotations

import hashlib
import json
import math
import pickle
import sys
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import studkit
from studkit import torchdata
from studkit.convert import ConvertOptions, convert
from studkit.errors import (
    DatasetFormatError,
    DatasetNotFoundError,
    MissingDependencyError,
    StudkitError,
    UsageError,
)
from studkit.format.layout import shard_name
from studkit.format.metadata import format_block, schema_errors
from studkit.format.schema import arrow_schema, field_descriptions
from studkit.loader import StudDataset, load
from studkit.profiles import load_profile
from studkit.sources.bagwriter import BagFormat, CmdMsg, ScanMsg, write_bag
from studkit.splits import SplitSettings

SPLIT_NAMES = ("train", "validation", "test")
CLASSES = ["Move-Forward", "Slight-Right-Turn", "Sharp-Right-Turn", "Slight-Left-Turn"]


@dataclass
class Truth:
    """Ground truth of a hand-written dataset, per split, in row order."""

    root: Path
    length: int
    n: int
    g: dict[str, npt.NDArray[np.int64]] = field(default_factory=dict)
    """Global instance number of each row."""

    def ranges(self, g: int) -> npt.NDArray[np.float32]:
        t, s = np.meshgrid(np.arange(self.length), np.arange(self.n), indexing="ij")
        return (g * 10000 + t * 100 + s).astype(np.float32)

    @staticmethod
    def linear(g: int, t: int) -> float:
        return float(np.float32(-0.25 * g - t))

    @staticmethod
    def angular(g: int, t: int) -> float:
        return float(np.float32(0.5 * g + t))

    @staticmethod
    def action(g: int, t: int) -> int:
        return (g + t) % 4

    @staticmethod
    def instance_id(g: int) -> str:
        return f"rec/{g + 1000}"


def _fixed(values: npt.NDArray[Any], *inner: int) -> pa.Array:
    arr: pa.Array = pa.array(values.reshape(-1))
    for size in reversed(inner):
        arr = pa.FixedSizeListArray.from_arrays(arr, size)
    return arr


def _stats(n: int, mean: list[float], std: list[float]) -> dict[str, Any]:
    return {
        "count": 10,
        "mean": mean,
        "std": std,
        **{k: [0.0] * n for k in ("min", "max", "q01", "q50", "q99")},
    }


def write_dataset(
    root: Path,
    *,
    rows: dict[str, int],
    length: int = 48,
    n: int = 16,
    shard_rows: int = 1000,
    classes: bool = False,
    name: str = "toy",
    version: str = "1.0.0",
    mean: list[float] | None = None,
    std: list[float] | None = None,
) -> Truth:
    """A real studkit dataset folder (schema-valid dataset.json, HF-named zstd shards)."""
    truth = Truth(root, length, n)
    (root / "data").mkdir(parents=True)
    schema = arrow_schema(length=length, n_sensors=n, classes=classes)
    start = 0
    splits: dict[str, Any] = {}
    t = np.arange(length)
    for split in SPLIT_NAMES:
        count = rows.get(split, 0)
        gs = np.arange(start, start + count, dtype=np.int64)
        start += count
        truth.g[split] = gs
        chunks = [gs[i : i + shard_rows] for i in range(0, count, shard_rows)]
        shards = []
        for j, part in enumerate(chunks):
            k = len(part)
            ranges = np.stack([truth.ranges(int(g)) for g in part]).astype(np.float32)
            cols: dict[str, pa.Array] = {
                "instance_id": pa.array([truth.instance_id(int(g)) for g in part]),
                "recording": pa.array(["rec"] * k),
                "segment": pa.array(np.zeros(k, np.int32)),
                "end": pa.array(part + 1000),
                "time": pa.array(part.astype(np.float64)),
                "timestamps": _fixed(np.tile(t.astype(np.float64), (k, 1)), length),
                "ranges": _fixed(ranges, length, n),
                "sync_bias": _fixed(np.zeros((k, length), np.float32), length),
                "domain": pa.array(["sim"] * k),
            }
            if classes:
                act = (part[:, None] + t[None, :]) % 4
                cols["action"] = _fixed(act.astype(np.int8), length)
            else:
                cols["linear"] = _fixed((-0.25 * part[:, None] - t).astype(np.float32), length)
                cols["angular"] = _fixed((0.5 * part[:, None] + t).astype(np.float32), length)
            table = pa.Table.from_arrays([cols[f.name] for f in schema], schema=schema)
            rel = shard_name(split, j, len(chunks))
            pq.write_table(table, root / rel, compression="zstd", row_group_size=64)
            data = (root / rel).read_bytes()
            shards.append(
                {
                    "path": rel,
                    "rows": k,
                    "bytes": len(data),
                    "sha256": hashlib.sha256(data).hexdigest(),
                }
            )
        splits[split] = {"rows": count, "shards": shards}
    sensors = [
        {
            "name": f"s{i}",
            "x": 0.0,
            "y": 0.0,
            "heading_deg": 0.0,
            "range_min": 0.1,
            "range_max": 5.0,
        }
        for i in range(n)
    ]
    labels: dict[str, Any] = {"kind": "classes", "classes": CLASSES} if classes else {}
    labels.setdefault("kind", "continuous")
    meta: dict[str, Any] = {
        "format": format_block(),
        "name": name,
        "version": version,
        "created": "2020-01-01T00:00:00Z",
        "studkit_version": studkit.__version__,
        "domain": ["sim"],
        "profile": {"name": "toy", "rate_hz": 10.0, "sensors": sensors},
        "instance": {"length": length, "stride": 1},
        "fields": field_descriptions(length=length, n_sensors=n, classes=classes),
        "labels": labels,
        "sync": {
            "method": "nearest",
            "tolerance_s": 0.1,
            "time_source": "header",
            "max_gap_s": 0.15,
        },
        "split": {
            "method": "random",
            "seed": 0,
            "ratios": {"train": 0.8, "validation": 0.1, "test": 0.1},
        },
        "splits": splits,
        "sources": [],
        "counts": {
            "scans_read": 0,
            "accepted": 0,
            "rejected": {},
            "instances": sum(rows.values()),
            "instances_per_split": {s: rows.get(s, 0) for s in SPLIT_NAMES},
            "dropped_for_leakage": 0,
        },
        "statistics": {
            "split": "train",
            "ranges": _stats(n, mean or [0.0] * n, std or [1.0] * n),
        },
    }
    assert schema_errors(meta) == []
    (root / "dataset.json").write_text(json.dumps(meta, indent=2), "utf-8")
    return truth


@pytest.fixture(scope="module")
def toy(tmp_path_factory: pytest.TempPathFactory) -> Truth:
    """Train in three shards (100 + 100 + 37), small validation and test splits."""
    root = tmp_path_factory.mktemp("toy") / "toy"
    return write_dataset(root, rows={"train": 237, "validation": 20, "test": 9}, shard_rows=100)


def expected_image(img: npt.NDArray[Any], rep_r: int, rep_c: int) -> npt.NDArray[Any]:
    """The paper's resize of a 12 x 16 image to 66 x 200, by hand."""
    big = np.repeat(np.repeat(img, rep_r, axis=0), rep_c, axis=1)
    return big[3:69, 4:204]


# --------------------------------------------------------------------------- content


def test_2d_default_view(toy: Truth) -> None:
    ds = load(toy.root)
    assert isinstance(ds, StudDataset) and len(ds) == 237
    assert ds.x_shape == (1, 66, 200)
    for i in (0, 99, 100, 236, -1):
        x, y = ds[i]
        g = int(toy.g["train"][i])
        assert x.shape == (1, 66, 200) and x.dtype == np.float32
        np.testing.assert_array_equal(x[0], expected_image(toy.ranges(g)[36:48], 6, 13))
        assert y == toy.angular(g, 47) and y.dtype == np.float32


def test_views_content(toy: Truth) -> None:
    g = int(toy.g["train"][150])
    raw = toy.ranges(g)
    x1, _ = load(toy.root, view="1d")[150]
    assert x1.shape == (192,)
    for k in range(12):
        for s in range(16):
            assert x1[k * 16 + s] == g * 10000 + (36 + k) * 100 + s
    x3, _ = load(toy.root, view="3d")[150]
    for c in range(3):
        np.testing.assert_array_equal(x3[c], expected_image(raw[12 + 12 * c : 24 + 12 * c], 6, 13))
    x3raw, _ = load(toy.root, view="3d", size=None)[150]
    np.testing.assert_array_equal(x3raw, raw[12:48].reshape(3, 12, 16))
    x2, _ = load(toy.root, view="2d", size=None, length=48)[150]
    np.testing.assert_array_equal(x2[0], raw)


def test_normalisations(tmp_path: Path) -> None:
    n = 4
    mean = [1.0, 2.0, 3.0, 4.0]
    std = [2.0, 0.5, 0.0, 4.0]
    truth = write_dataset(tmp_path / "d", rows={"train": 5}, n=n, mean=mean, std=std)
    raw = truth.ranges(3)[36:48].astype(np.float64)
    x, _ = load(truth.root, view="1d", normalize="standard")[3]
    safe = np.array([2.0, 0.5, 1.0, 4.0])  # a constant sensor is only centred
    np.testing.assert_allclose(x, ((raw - np.array(mean)) / safe).reshape(-1), rtol=1e-6)
    x, _ = load(truth.root, view="2d", normalize="paper")[3]
    big = np.repeat(np.repeat((raw - 2.5) / 5, 6, axis=0), 50, axis=1)  # 4 * 50 = 200
    np.testing.assert_allclose(x[0], big[3:69, :], rtol=1e-6)


def test_standard_without_statistics(tmp_path: Path) -> None:
    truth = write_dataset(tmp_path / "d", rows={"train": 3})
    meta = json.loads((truth.root / "dataset.json").read_text())
    meta["statistics"]["ranges"]["mean"] = [None] * 16
    (truth.root / "dataset.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetFormatError, match="statistics"):
        load(truth.root, normalize="standard")


def test_targets(toy: Truth) -> None:
    g = int(toy.g["validation"][4])
    _, y = load(toy.root, split="validation", target="linear")[4]
    assert y == toy.linear(g, 47)
    _, y = load(toy.root, split="validation", target="both")[4]
    assert y.shape == (2,) and y.dtype == np.float32
    assert list(y) == [toy.linear(g, 47), toy.angular(g, 47)]
    _, y = load(toy.root, split="validation", target="angular")[4]
    assert y == toy.angular(g, 47)
    with pytest.raises(UsageError, match="unknown target"):
        load(toy.root, target="speed")
    with pytest.raises(UsageError, match=r"no action labels.*angular, linear, both"):
        load(toy.root, target="class")


def test_class_labels(tmp_path: Path) -> None:
    truth = write_dataset(tmp_path / "uci", rows={"train": 30, "test": 7}, n=24, classes=True)
    ds = load(truth.root, split="test", view="1d")
    assert ds.classes == CLASSES
    xs, ys = ds.arrays()
    assert xs.shape == (7, 12 * 24) and ys.dtype == np.int64
    for i, g in enumerate(truth.g["test"].tolist()):
        assert ys[i] == truth.action(g, 47)
        np.testing.assert_array_equal(xs[i], truth.ranges(g)[36:].reshape(-1))
    assert load(truth.root, target="class")[0][1] == truth.action(0, 47)
    x3, _ = load(truth.root, view="3d")[2]
    big = np.repeat(np.repeat(truth.ranges(2)[36:48], 6, axis=0), 9, axis=1)  # 24 * 9 = 216
    np.testing.assert_array_equal(x3[2], big[3:69, 8:208])
    with pytest.raises(UsageError, match=r"no angular labels.*class"):
        load(truth.root, target="angular")


def test_instance_ids_align(toy: Truth) -> None:
    ds = load(toy.root, view="1d", size=None)
    ids = ds.instance_ids
    assert len(ids) == len(ds)
    assert ids == [toy.instance_id(int(g)) for g in toy.g["train"]]
    for i in (0, 120, 236):
        g = int(ids[i].split("/")[1]) - 1000
        assert ds[i][0][0] == g * 10000 + 36 * 100


def test_arrays(toy: Truth) -> None:
    x, y = load(toy.root, split="test", view="2d").arrays()
    assert x.shape == (9, 1, 66, 200) and y.shape == (9,)
    for i, g in enumerate(toy.g["test"].tolist()):
        np.testing.assert_array_equal(x[i, 0], expected_image(toy.ranges(g)[36:], 6, 13))
        assert y[i] == toy.angular(g, 47)


def _decode(x: npt.NDArray[np.float32]) -> list[int]:
    """Instance number of each row of a 1-D batch (its first value is g * 10000 + 3600)."""
    return [int(v) // 10000 for v in x[:, 0].tolist()]


def test_batches(toy: Truth) -> None:
    ds = load(toy.root, view="1d")
    train = toy.g["train"].tolist()
    ordered = [g for x, _ in ds.batches(50) for g in _decode(x)]
    assert ordered == train
    sizes = [len(x) for x, _ in ds.batches(50)]
    assert sizes == [50, 50, 50, 50, 37]
    first = [(x.copy(), y.copy()) for x, y in ds.batches(64, shuffle=True, seed=7)]
    again = list(ds.batches(64, shuffle=True, seed=7))
    for (xa, ya), (xb, yb) in zip(first, again, strict=True):
        np.testing.assert_array_equal(xa, xb)
        np.testing.assert_array_equal(ya, yb)
    shuffled = [g for x, _ in first for g in _decode(x)]
    assert shuffled != train and sorted(shuffled) == train  # every index exactly once
    for x, y in first:  # labels stay with their instance across shards
        for g, label in zip(_decode(x), y.tolist(), strict=True):
            assert label == toy.angular(g, 47)
    other = [g for x, _ in ds.batches(64, shuffle=True, seed=8) for g in _decode(x)]
    assert other != shuffled
    dropped = [len(x) for x, _ in ds.batches(64, shuffle=True, seed=7, drop_last=True)]
    assert dropped == [64, 64, 64]
    kept = [g for x, _ in ds.batches(64, shuffle=True, seed=7, drop_last=True) for g in _decode(x)]
    assert kept == shuffled[:192] and len(set(kept)) == 192
    with pytest.raises(UsageError, match="batch_size"):
        ds.batches(0)
    fresh = load(toy.root, view="1d")  # shards load lazily as single-instance batches reach them
    pairs = [
        (g, float(y[0])) for x, y in fresh.batches(1, shuffle=True, seed=3) for g in _decode(x)
    ]
    assert sorted(g for g, _ in pairs) == train
    assert all(label == toy.angular(g, 47) for g, label in pairs)


def test_indexing(toy: Truth) -> None:
    ds = load(toy.root, view="1d", split="validation")
    assert _decode(ds[-1][0][None])[0] == int(toy.g["validation"][-1])
    with pytest.raises(IndexError):
        ds[20]
    with pytest.raises(IndexError):
        ds[-21]
    with pytest.raises(TypeError):
        ds["0"]  # type: ignore[index]
    x, _ = ds.take([3, -1, 3])
    assert _decode(x) == [int(toy.g["validation"][i]) for i in (3, 19, 3)]
    assert ds.info["name"] == "toy"
    assert "toy@1.0.0" in repr(ds)


def test_pickle_reopens_lazily(toy: Truth) -> None:
    ds = load(toy.root, view="3d")
    x0, y0 = ds[200]
    blob = pickle.dumps(ds)
    assert len(blob) < 200_000  # the loaded ranges do not travel
    again = pickle.loads(blob)
    x1, y1 = again[200]
    np.testing.assert_array_equal(x0, x1)
    assert y0 == y1


def test_empty_split(toy: Truth) -> None:
    truth = write_dataset(toy.root.parent / "empty", rows={"train": 3})
    ds = load(truth.root, split="test", view="3d")
    assert len(ds) == 0 and list(ds.batches()) == []
    x, y = ds.arrays()
    assert x.shape == (0, 3, 66, 200) and y.shape == (0,)


# --------------------------------------------------------------------------- finding datasets


def test_load_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    home = tmp_path / "home"
    monkeypatch.setenv("STUDKIT_HOME", str(home))
    folder = home / "datasets" / "stud"
    for v in ("1.9.0", "1.10.0-rc.1", "1.10.0", "1.2.3"):
        write_dataset(folder / v, rows={"train": 2}, name="stud", version=v)
    (folder / ".1.11.0.partial-123").mkdir()  # a conversion in progress is not a version
    (folder / "notes").mkdir()
    assert load("stud").info["version"] == "1.10.0"
    assert studkit.load("stud@1.9.0").info["version"] == "1.9.0"
    assert load("stud/1.10.0-rc.1").info["version"] == "1.10.0-rc.1"
    with pytest.raises(DatasetNotFoundError, match=r"no version 2\.0\.0.*1\.2\.3, 1\.9\.0"):
        load("stud@2.0.0")
    with pytest.raises(DatasetNotFoundError, match=r"no dataset 'other' under .*home"):
        load("other")
    (folder / "1.10.0" / "dataset.json").unlink()
    with pytest.raises(DatasetNotFoundError, match=r"no dataset\.json"):
        load("stud")


def test_bad_sources(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("STUDKIT_HOME", str(tmp_path / "home"))
    with pytest.raises(DatasetNotFoundError, match="no dataset folder"):
        load(tmp_path / "missing")
    with pytest.raises(DatasetNotFoundError, match="no dataset folder"):
        load(str(tmp_path / "a" / "b" / "c"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetNotFoundError, match=r"no dataset\.json"):
        load(tmp_path / "empty")
    err = DatasetNotFoundError("x")
    assert isinstance(err, FileNotFoundError) and isinstance(err, StudkitError)


def test_bad_options(toy: Truth) -> None:
    with pytest.raises(UsageError, match=r"unknown split 'dev'.*train, validation, test"):
        load(toy.root, split="dev")
    with pytest.raises(UsageError, match=r"51 samples.*only 48"):
        load(toy.root, view="3d", length=17)
    with pytest.raises(UsageError, match="only 48"):
        load(toy.root, view="1d", length=49)
    with pytest.raises(UsageError, match="unknown view"):
        load(toy.root, view="4d")
    with pytest.raises(UsageError, match="1d view"):
        load(toy.root, view="1d", size=(66, 200))


def test_unknown_major_format_version(tmp_path: Path) -> None:
    truth = write_dataset(tmp_path / "d", rows={"train": 2})
    meta = json.loads((truth.root / "dataset.json").read_text())
    meta["format"]["version"] = "2.0"
    (truth.root / "dataset.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetFormatError, match=r"format version 2\.0"):
        load(truth.root)


def test_shard_rows_must_match(tmp_path: Path) -> None:
    truth = write_dataset(tmp_path / "d", rows={"train": 12}, shard_rows=5)
    meta = json.loads((truth.root / "dataset.json").read_text())
    meta["splits"]["train"]["shards"][1]["rows"] = 6
    meta["splits"]["train"]["rows"] = 13
    (truth.root / "dataset.json").write_text(json.dumps(meta))
    ds = load(truth.root)
    ds[0]  # the first shard is fine
    with pytest.raises(DatasetFormatError, match=r"5 rows, but dataset\.json says 6"):
        ds[7]
    meta["splits"]["train"]["rows"] = 12
    (truth.root / "dataset.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetFormatError, match="shards list 13"):
        load(truth.root)


def test_shard_type_must_match(tmp_path: Path) -> None:
    truth = write_dataset(tmp_path / "d", rows={"train": 4}, n=8)
    meta = json.loads((truth.root / "dataset.json").read_text())
    meta["fields"]["ranges"]["shape"] = [48, 16]
    meta["profile"]["sensors"] = meta["profile"]["sensors"] * 2
    (truth.root / "dataset.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetFormatError, match=r"'ranges' is .*describes"):
        load(truth.root)[0]


def test_missing_shard(tmp_path: Path) -> None:
    truth = write_dataset(tmp_path / "d", rows={"train": 4})
    (truth.root / "data" / "train-00000-of-00001.parquet").unlink()
    with pytest.raises(DatasetFormatError, match="missing"):
        load(truth.root)[0]


# --------------------------------------------------------------------------- torch


def test_torch_missing(toy: Truth, monkeypatch: pytest.MonkeyPatch) -> None:
    for name in [m for m in sys.modules if m == "torch" or m.startswith("torch.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "torch", None)  # as if torch were not installed
    with pytest.raises(MissingDependencyError, match=r"pip install torch==2\.13\.0.*bench"):
        load(toy.root).torch()


class StandIn(np.ndarray):
    """Marks what the stand-in torch turned into a 'tensor'."""


def test_torch_glue_with_a_stand_in(toy: Truth, monkeypatch: pytest.MonkeyPatch) -> None:
    """The wrapper's own logic, with a tiny stand-in for torch (the real one is tested below)."""
    fake = types.ModuleType("torch")
    utils = types.ModuleType("torch.utils")
    data = types.ModuleType("torch.utils.data")
    data.Dataset = type("Dataset", (), {})  # type: ignore[attr-defined]
    fake.from_numpy = lambda a: a.view(StandIn)  # type: ignore[attr-defined]
    fake.as_tensor = lambda a: np.asarray(a).view(StandIn)  # type: ignore[attr-defined]
    fake.utils = utils  # type: ignore[attr-defined]
    utils.data = data  # type: ignore[attr-defined]
    for name, mod in (("torch", fake), ("torch.utils", utils), ("torch.utils.data", data)):
        monkeypatch.setitem(sys.modules, name, mod)
    torchdata.torch_class.cache_clear()
    try:
        tds = load(toy.root, view="1d").torch()
        assert isinstance(tds, data.Dataset) and len(tds) == 237
        g = int(toy.g["train"][150])
        x, y = tds[150]
        assert isinstance(x, StandIn) and isinstance(y, StandIn)
        assert x[0] == g * 10000 + 3600 and y == toy.angular(g, 47)
        items = tds.__getitems__([150, 3])
        assert [int(x[0]) // 10000 for x, _ in items] == [g, int(toy.g["train"][3])]
        assert [float(y) for _, y in items] == [toy.angular(g, 47), toy.angular(3, 47)]
        again = pickle.loads(pickle.dumps(tds))
        assert type(again).__name__ == "TorchStudDataset" and len(again) == 237
    finally:
        torchdata.torch_class.cache_clear()


def test_torch_dataset(toy: Truth) -> None:
    torch = pytest.importorskip("torch")
    tds = load(toy.root, view="1d").torch()
    assert isinstance(tds, torch.utils.data.Dataset) and len(tds) == 237
    x, y = tds[5]
    g = int(toy.g["train"][5])
    assert x.shape == (192,) and float(y) == toy.angular(g, 47)
    loader = torch.utils.data.DataLoader(tds, batch_size=40)
    xb, yb = next(iter(loader))
    assert xb.shape == (40, 192) and yb.shape == (40,)
    assert int(xb[7, 0]) // 10000 == int(toy.g["train"][7])
    again = pickle.loads(pickle.dumps(tds))  # what spawned DataLoader workers receive
    assert len(again) == 237 and float(again[5][1]) == toy.angular(g, 47)


# --------------------------------------------------------------------------- through convert


def test_converted_dataset(tmp_path: Path) -> None:
    """Bags with known echo distances -> convert -> load gives those distances back by id."""
    profile = load_profile("p3dx")
    scans, cmds = [], []
    n_scans = 300
    dist = np.zeros((n_scans, profile.n_sensors))
    t0 = 1_600_000_000_000_000_000
    for k in range(n_scans):
        t = t0 + k * 100_000_000
        points = []
        for s, sensor in enumerate(profile.sensors):
            r = 0.3 + 0.01 * ((k * 7 + s * 13) % 400)  # 0.3 .. 4.29 m along the heading
            h = math.radians(sensor.heading_deg)
            px, py = sensor.x + r * math.cos(h), sensor.y + r * math.sin(h)
            points.append((px, py))
            dist[k, s] = math.hypot(px, py)
        scans.append(ScanMsg(t + 1000, t, points))
        cmds.append(CmdMsg(t - 20_000_000, 0.001 * k, -0.002 * k))
    bags = tmp_path / "bags"
    bags.mkdir()
    write_bag(bags / "rec.bag", BagFormat.ROS1, scans, cmds)
    out = tmp_path / "ds"
    options = ConvertOptions(profile=profile, split=SplitSettings(block_size=40), max_shard_rows=70)
    convert([bags], out, options)
    total = 0
    for split in SPLIT_NAMES:
        ds = load(out, split=split, view="1d", target="both")
        ids = ds.instance_ids
        total += len(ds)
        if not len(ds):
            continue
        x, y = ds.arrays()
        for i, iid in enumerate(ids):
            end = int(iid.rsplit("/", 1)[1])  # every scan is accepted: sample index = scan index
            want = dist[end - 11 : end + 1].reshape(-1)
            np.testing.assert_allclose(x[i], want, atol=2e-5)
            np.testing.assert_allclose(y[i], [0.001 * end, -0.002 * end], rtol=1e-6)
        x3, _ = load(out, split=split, view="3d", size=None)[len(ds) - 1]
        end = int(ids[-1].rsplit("/", 1)[1])
        np.testing.assert_allclose(x3, dist[end - 35 : end + 1].reshape(3, 12, 16), atol=2e-5)
    assert total > 150

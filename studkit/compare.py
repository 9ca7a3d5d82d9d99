"""Side-by-side facts of datasets (`studkit compare`): size, labels, ranges, time, leakage.

Everything is computed over a dataset's *distinct* samples: each recording's samples are rebuilt
from the instances' windows (sample `end - L + 1 + k` of the recording is position k of the
instance ending at `end`), so a sample that 48 overlapping windows hold counts once. Pairs of
samples `h` apart count only inside one segment. All of it is vectorised over the whole dataset.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from studkit.constants import SPLITS
from studkit.format.metadata import read_metadata
from studkit.format.rows import DatasetRows, read_rows
from studkit.loader import resolve_dataset

Bools = npt.NDArray[np.bool_]
F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

SATURATION_FRACTION = 0.98
"""A reading is saturated when it is at least this fraction of its sensor's upper bound."""
MAX_LAG = 50
"""Longest lag, in samples, of the temporal autocorrelation curve."""
HISTOGRAM_BINS = 40
QUANTILES = (0.01, 0.25, 0.5, 0.75, 0.99)


def _num(x: float) -> float | None:
    """A float for JSON: None where it is not finite."""
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class SensorRanges:
    """Per-sensor statistics of the distinct samples' ranges, metres."""

    names: tuple[str, ...]
    mean: tuple[float, ...]
    std: tuple[float, ...]
    minimum: tuple[float, ...]
    q01: tuple[float, ...]
    q25: tuple[float, ...]
    q50: tuple[float, ...]
    q75: tuple[float, ...]
    q99: tuple[float, ...]
    maximum: tuple[float, ...]

    def to_dict(self) -> dict[str, Any]:
        keys = ("mean", "std", "minimum", "q01", "q25", "q50", "q75", "q99", "maximum")
        out: dict[str, Any] = {"names": list(self.names)}
        out.update({k: [_num(v) for v in getattr(self, k)] for k in keys})
        return out


@dataclass(frozen=True)
class Histogram:
    """Counts of one label: per class (`categories`), or in bins between `edges`."""

    label: str
    counts: tuple[int, ...]
    edges: tuple[float, ...] = ()
    categories: tuple[str, ...] = ()
    unit: str | None = None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"label": self.label, "counts": list(self.counts)}
        if self.categories:
            out["categories"] = list(self.categories)
        else:
            out["edges"] = [_num(e) for e in self.edges]
            out["unit"] = self.unit
        return out


@dataclass(frozen=True)
class ValueSummary:
    """mean, std (population), min, q01, q50, q99, max of one continuous label."""

    label: str
    unit: str | None
    mean: float
    std: float
    minimum: float
    q01: float
    q50: float
    q99: float
    maximum: float

    def to_dict(self) -> dict[str, Any]:
        keys = ("mean", "std", "minimum", "q01", "q50", "q99", "maximum")
        return {"label": self.label, "unit": self.unit, **{k: _num(getattr(self, k)) for k in keys}}


@dataclass(frozen=True)
class Labels:
    """Label kind and distribution, and how often the label changes between neighbours."""

    kind: str
    histograms: tuple[Histogram, ...]
    summaries: tuple[ValueSummary, ...]
    changes: int
    pairs: int

    @property
    def change_fraction(self) -> float:
        return self.changes / self.pairs if self.pairs else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "histograms": [h.to_dict() for h in self.histograms],
            "summaries": [s.to_dict() for s in self.summaries],
            "changes": self.changes,
            "pairs": self.pairs,
            "change_fraction": _num(self.change_fraction),
        }


@dataclass(frozen=True)
class Leakage:
    """Test instances whose window shares a raw sample with a train instance's window."""

    test_instances: int
    sharing: int

    @property
    def fraction(self) -> float:
        return self.sharing / self.test_instances if self.test_instances else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {
            "test_instances": self.test_instances,
            "sharing_with_train": self.sharing,
            "fraction": _num(self.fraction),
        }


@dataclass(frozen=True)
class DatasetFacts:
    """What `studkit compare` shows of one dataset."""

    title: str
    path: str
    profile: str
    n_sensors: int
    rate_hz: float
    recordings: int
    duration_s: float
    samples: int
    instances: dict[str, int]
    split_method: str
    labels: Labels
    saturated_fraction: float
    ranges: SensorRanges
    autocorrelation: tuple[float, ...]
    """Mean over sensors of the lag-h correlation of ranges, h = 1 .. MAX_LAG samples."""
    leakage: Leakage
    notes: tuple[str, ...] = field(default=())

    @property
    def neighbour_correlation(self) -> float:
        return self.autocorrelation[0] if self.autocorrelation else math.nan

    def to_dict(self) -> dict[str, Any]:
        return {
            "title": self.title,
            "path": self.path,
            "profile": self.profile,
            "sensors": self.n_sensors,
            "rate_hz": self.rate_hz,
            "recordings": self.recordings,
            "duration_s": self.duration_s,
            "samples": self.samples,
            "instances": dict(self.instances),
            "split_method": self.split_method,
            "labels": self.labels.to_dict(),
            "saturated_fraction": _num(self.saturated_fraction),
            "saturation_threshold": f">= {SATURATION_FRACTION:g} x the sensor's upper bound",
            "ranges": self.ranges.to_dict(),
            "neighbour_correlation": _num(self.neighbour_correlation),
            "autocorrelation": {
                "lags": list(range(1, len(self.autocorrelation) + 1)),
                "lag_s": [h / self.rate_hz for h in range(1, len(self.autocorrelation) + 1)],
                "values": [_num(v) for v in self.autocorrelation],
            },
            "leakage": self.leakage.to_dict(),
            "notes": list(self.notes),
        }


@dataclass(frozen=True)
class _Samples:
    """The distinct samples of a dataset, each recording's at `offset + index` of the arrays."""

    covered: Bools
    segment: I64
    """A key unique per (recording, segment); -1 where no instance covers the sample."""
    time: F64
    ranges: F32
    labels: dict[str, npt.NDArray[Any]]
    train: Bools
    window_start: I64
    window_end: I64


def _samples(rows: DatasetRows, label_columns: Sequence[str]) -> _Samples:
    length, n = rows.length, rows.n_sensors
    _, rec = np.unique(rows.recording, return_inverse=True)
    rec = rec.reshape(-1).astype(np.int64)
    size = np.zeros(int(rec.max()) + 1 if rec.size else 0, dtype=np.int64)
    np.maximum.at(size, rec, rows.end + 1)
    offset = np.cumsum(size) - size
    end = offset[rec] + rows.end
    win = end[:, None] - (length - 1) + np.arange(length)
    total = int(size.sum())
    covered = np.zeros(total, dtype=np.bool_)
    covered[win] = True
    seg_key = rec * (int(rows.segment.max()) + 1 if rows.segment.size else 1) + rows.segment
    segment = np.full(total, -1, dtype=np.int64)
    segment[win] = seg_key[:, None]
    time = np.zeros(total, dtype=np.float64)
    time[win] = rows.columns["timestamps"]
    ranges = np.zeros((total, n), dtype=np.float32)
    ranges[win.reshape(-1)] = rows.columns["ranges"].reshape(-1, n)
    labels: dict[str, npt.NDArray[Any]] = {}
    for c in label_columns:
        values = rows.columns[c]
        labels[c] = np.zeros(total, dtype=values.dtype)
        labels[c][win] = values
    train = np.zeros(total, dtype=np.bool_)
    train[win[rows.split == 0]] = True
    return _Samples(covered, segment, time, ranges, labels, train, win[:, 0], end)


def _pairs(s: _Samples, lag: int) -> I64:
    """Index g of every pair (g, g + lag) of covered samples in one segment."""
    a, b = s.segment[:-lag], s.segment[lag:]
    return np.flatnonzero(s.covered[:-lag] & s.covered[lag:] & (a == b)).astype(np.int64)


def _correlation(x: F64, y: F64) -> float:
    """Mean over columns of the Pearson correlation of x and y (columns without spread skipped)."""
    if x.shape[0] < 2:
        return math.nan
    xm, ym = x - x.mean(axis=0), y - y.mean(axis=0)
    den = np.sqrt((xm * xm).sum(axis=0) * (ym * ym).sum(axis=0))
    ok = den > 0
    if not ok.any():
        return math.nan
    return float(np.mean((xm * ym).sum(axis=0)[ok] / den[ok]))


def autocorrelation(s: _Samples, max_lag: int = MAX_LAG) -> tuple[float, ...]:
    """Lag-h correlation of each sensor's ranges (mean over sensors), h = 1 .. max_lag."""
    r = s.ranges.astype(np.float64)
    out = []
    for lag in range(1, min(max_lag, max(r.shape[0] - 1, 0)) + 1):
        g = _pairs(s, lag)
        out.append(_correlation(r[g], r[g + lag]))
    return tuple(out)


def _duration(s: _Samples, rate_hz: float) -> float:
    """Sum over segments of newest minus oldest covered time, plus one period each."""
    seg, t = s.segment[s.covered], s.time[s.covered]
    if not seg.size:
        return 0.0
    first = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
    last = np.r_[first[1:] - 1, seg.size - 1]
    return float((t[last] - t[first]).sum() + first.size / rate_hz)


def _sensor_ranges(values: F64, names: tuple[str, ...]) -> SensorRanges:
    if not values.shape[0]:
        empty = (math.nan,) * len(names)
        return SensorRanges(names, *(empty,) * 9)
    q = np.quantile(values, QUANTILES, axis=0)

    def t(a: npt.NDArray[Any]) -> tuple[float, ...]:
        return tuple(float(v) for v in a)

    return SensorRanges(
        names,
        t(values.mean(axis=0)),
        t(values.std(axis=0)),
        t(values.min(axis=0)),
        t(q[0]),
        t(q[1]),
        t(q[2]),
        t(q[3]),
        t(q[4]),
        t(values.max(axis=0)),
    )


def _summary(label: str, unit: str | None, v: F64) -> ValueSummary:
    if not v.size:
        return ValueSummary(label, unit, *(math.nan,) * 7)
    q01, q50, q99 = np.quantile(v, (0.01, 0.5, 0.99))
    return ValueSummary(
        label,
        unit,
        float(v.mean()),
        float(v.std()),
        float(v.min()),
        float(q01),
        float(q50),
        float(q99),
        float(v.max()),
    )


def _labels(s: _Samples, meta: dict[str, Any]) -> Labels:
    labels = meta.get("labels", {"kind": "continuous"})
    kind = str(labels.get("kind", "continuous"))
    g = _pairs(s, 1)
    changed = np.zeros(g.size, dtype=np.bool_)
    for values in s.labels.values():
        changed |= values[g] != values[g + 1]
    if kind == "classes":
        classes = tuple(str(c) for c in labels.get("classes", []))
        action = s.labels["action"][s.covered].astype(np.int64)
        counts = np.bincount(action, minlength=len(classes))[: len(classes)]
        hist = Histogram("action", tuple(int(c) for c in counts), categories=classes)
        return Labels(kind, (hist,), (), int(changed.sum()), int(g.size))
    fields = meta.get("fields", {})
    hists, sums = [], []
    for name, values in s.labels.items():
        v = values[s.covered].astype(np.float64)
        unit = fields.get(name, {}).get("unit")
        if v.size:
            counts, edges = np.histogram(v, bins=HISTOGRAM_BINS)
            hist = Histogram(name, tuple(counts.tolist()), tuple(edges.tolist()), unit=unit)
        else:
            hist = Histogram(name, (), unit=unit)
        hists.append(hist)
        sums.append(_summary(name, unit, v))
    return Labels(kind, tuple(hists), tuple(sums), int(changed.sum()), int(g.size))


def _upper_bounds(meta: dict[str, Any]) -> F64:
    """Each sensor's upper bound: the centre distance of range_max along its heading."""
    out = []
    for s in meta["profile"]["sensors"]:
        h = math.radians(float(s["heading_deg"]))
        r = float(s["range_max"])
        out.append(math.hypot(float(s["x"]) + r * math.cos(h), float(s["y"]) + r * math.sin(h)))
    return np.array(out, dtype=np.float64)


def _leakage(s: _Samples, split: npt.NDArray[np.int8]) -> Leakage:
    test = split == SPLITS.index("test")
    prefix = np.r_[0, np.cumsum(s.train, dtype=np.int64)]
    a, b = s.window_start[test], s.window_end[test]
    sharing = int(((prefix[b + 1] - prefix[a]) > 0).sum())
    return Leakage(int(test.sum()), sharing)


def facts(rows: DatasetRows, label_columns: Sequence[str]) -> DatasetFacts:
    """Everything `compare` shows, from a dataset's rows (with timestamps, ranges and labels)."""
    meta = rows.meta
    s = _samples(rows, label_columns)
    profile = meta["profile"]
    rate = float(profile["rate_hz"])
    names = tuple(str(x["name"]) for x in profile["sensors"])
    cov = s.ranges[s.covered].astype(np.float64)
    upper = _upper_bounds(meta)
    saturated = float((cov >= SATURATION_FRACTION * upper).mean()) if cov.size else math.nan
    notes = tuple(str(n) for src in meta.get("sources", []) for n in src.get("notes", []))
    return DatasetFacts(
        title=f"{meta.get('name')}@{meta.get('version')}",
        path=str(rows.root),
        profile=str(profile.get("name")),
        n_sensors=rows.n_sensors,
        rate_hz=rate,
        recordings=len(np.unique(rows.recording)),
        duration_s=_duration(s, rate),
        samples=int(s.covered.sum()),
        instances={name: int((rows.split == k).sum()) for k, name in enumerate(SPLITS)},
        split_method=str(meta.get("split", {}).get("method", "")),
        labels=_labels(s, meta),
        saturated_fraction=saturated,
        ranges=_sensor_ranges(cov, names),
        autocorrelation=autocorrelation(s),
        leakage=_leakage(s, rows.split),
        notes=tuple(dict.fromkeys(notes)),
    )


def unique_titles(datasets: Sequence[DatasetFacts]) -> list[str]:
    """Each dataset's `name@version`, or its path where two share one."""
    titles = [d.title for d in datasets]
    return [d.path if titles.count(d.title) > 1 else d.title for d in datasets]


def label_columns(meta: dict[str, Any]) -> tuple[str, ...]:
    """The shard columns that hold a dataset's labels."""
    kind = meta.get("labels", {}).get("kind", "continuous")
    return ("action",) if kind == "classes" else ("linear", "angular")


def compare_datasets(sources: Sequence[str | os.PathLike[str]]) -> list[DatasetFacts]:
    """Facts of each dataset (a folder or a name under $STUDKIT_HOME/datasets), in order."""
    out = []
    for source in sources:
        root = resolve_dataset(source)
        columns = label_columns(read_metadata(root))
        rows = read_rows(root, ["timestamps", "ranges", *columns])
        out.append(facts(rows, columns))
    return out

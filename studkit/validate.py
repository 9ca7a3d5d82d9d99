"""`studkit validate DIR|URL`: check a dataset folder against the format, independently of the
writer.

Every expectation is recomputed here from dataset.json and the files themselves (checksums, shard
names, Arrow schema, per-instance invariants, split leakage, counts), so a bug in the writer shows
up as a finding instead of being reproduced. Shards are read in record batches and checked with
numpy, so memory stays bounded by the batch and one small ledger per recording.

The folder is a local Path or a :class:`~studkit.store.Location` (a dataset behind a URL, read in
place): every file is streamed from the store through sha256 (one listing, then one read per
file), and each shard is then fetched once more, whole, to check its content from memory, so a
remote check holds one shard at a time and reads the dataset twice.
"""

from __future__ import annotations

import enum
import hashlib
import json
import math
import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from studkit.constants import SPLITS
from studkit.errors import DatasetFormatError, StorageError
from studkit.format.metadata import check_format_version, reject_json_constant, schema_errors
from studkit.format.schema import arrow_schema
from studkit.store import Location

__all__ = ["Check", "Finding", "Severity", "Summary", "ValidationReport", "validate_dataset"]

Bools = npt.NDArray[np.bool_]
F64 = npt.NDArray[np.float64]
U64 = npt.NDArray[np.uint64]

DATASET_JSON = "dataset.json"
CHECKSUMS = "checksums.sha256"
HUB_FILES = (".gitattributes",)
"""Files the Hub keeps in every repository (not the dataset's), ignored in an hf:// folder."""
REQUIRED = ("README.md", "report.json")
"""Files of the layout (SPEC.md section 4) besides dataset.json, the checksums and the shards."""
MAX_PER_CHECK = 20
"""Per-instance findings shown per check and file; the rest are counted in one '... more' line."""
BATCH_ROWS = 4096
TIME_SLACK_S = 1e-9
RANGE_SLACK = 1e-5
"""Relative slack on the range bounds: the writer clamps to float32-rounded bounds."""
DOMAINS = ("real", "sim")
SHARD_RE = re.compile(r"data/(train|validation|test)-[0-9]{5}-of-[0-9]{5}\.parquet")
LINE_RE = re.compile(r"([0-9a-fA-F]{64}) [ *](.+)")
SPLIT_BIT = {s: 1 << i for i, s in enumerate(SPLITS)}
_MIX = np.uint64(0x9E3779B97F4A7C15)


class Check(enum.StrEnum):
    METADATA = "metadata"
    LAYOUT = "layout"
    CHECKSUM = "checksum"
    SHARDS = "shards"
    SCHEMA = "schema"
    ROWS = "rows"
    TIMESTAMPS = "timestamps"
    SYNC_BIAS = "sync_bias"
    RANGES = "ranges"
    LABELS = "labels"
    IDS = "ids"
    DOMAIN = "domain"
    LEAKAGE = "leakage"
    CONSISTENCY = "consistency"
    COUNTS = "counts"
    STATISTICS = "statistics"


class Severity(enum.StrEnum):
    ERROR = "error"
    WARNING = "warning"


@dataclass(frozen=True)
class Finding:
    """One problem: which check, how bad, the file (relative to the dataset folder), one line."""

    check: Check
    severity: Severity
    file: str
    message: str

    def __str__(self) -> str:
        return f"{self.severity}: [{self.check}] {self.file}: {self.message}"

    def to_dict(self) -> dict[str, str]:
        return {
            "check": self.check.value,
            "severity": self.severity.value,
            "file": self.file,
            "message": self.message,
        }


@dataclass(frozen=True)
class Summary:
    """What was looked at: rows per split, shards whose content was read, bytes hashed."""

    instances_per_split: dict[str, int]
    shards_checked: int
    bytes_hashed: int
    shared_samples: int
    """Raw samples found in more than one split (a warning for split method 'random')."""


@dataclass(frozen=True)
class ValidationReport:
    root: Path | Location
    findings: tuple[Finding, ...]
    summary: Summary

    @property
    def errors(self) -> list[Finding]:
        return [f for f in self.findings if f.severity is Severity.ERROR]

    @property
    def warnings(self) -> list[Finding]:
        return [f for f in self.findings if f.severity is Severity.WARNING]

    @property
    def ok(self) -> bool:
        return not self.errors

    def summary_line(self) -> str:
        """One line: instances per split, shards, bytes hashed, errors and warnings."""
        per = self.summary.instances_per_split
        splits = ", ".join(f"{k} {v}" for k, v in per.items())
        return (
            f"{sum(per.values())} instances ({splits}), {self.summary.shards_checked} shards, "
            f"{self.summary.bytes_hashed:,} bytes hashed; {len(self.errors)} errors, "
            f"{len(self.warnings)} warnings"
        )

    def to_dict(self) -> dict[str, Any]:
        """The report as JSON-ready data, for `studkit validate --json`."""
        return {
            "root": self.root.url if isinstance(self.root, Location) else str(self.root),
            "ok": self.ok,
            "summary": asdict(self.summary),
            "findings": [f.to_dict() for f in self.findings],
        }


class _Collector:
    """Findings in order; per-instance ones capped per (check, file)."""

    def __init__(self) -> None:
        self.findings: list[Finding] = []
        self._shown: dict[tuple[Check, str], int] = {}
        self._more: dict[tuple[Check, str], int] = {}

    def add(self, check: Check, file: str, msg: str, sev: Severity = Severity.ERROR) -> None:
        self.findings.append(Finding(check, sev, file, msg))

    def rows(self, check: Check, file: str, bad: Bools, describe: Callable[[int], str]) -> None:
        """One error per flagged row, at most MAX_PER_CHECK per check and file."""
        where = np.flatnonzero(bad)
        key = (check, file)
        room = max(0, MAX_PER_CHECK - self._shown.get(key, 0))
        for i in where[:room].tolist():
            self.add(check, file, describe(i))
        self._shown[key] = self._shown.get(key, 0) + min(room, where.size)
        self._more[key] = self._more.get(key, 0) + max(0, where.size - room)

    def close(self) -> tuple[Finding, ...]:
        for (check, file), n in self._more.items():
            if n:
                self.add(check, file, f"... and {n} more {check} findings in this file")
        self._more.clear()
        return tuple(self.findings)


def _py(value: Any) -> Any:
    """A numpy or Arrow scalar as a plain Python value, for messages."""
    return value.as_py() if hasattr(value, "as_py") else getattr(value, "item", lambda: value)()


@dataclass(frozen=True)
class _Rows:
    """Per-row findings of one batch, each 'instance ID: message', through the collector's cap."""

    out: _Collector
    file: str
    ids: Any

    def flag(self, check: Check, bad: Bools, text: str, *values: Any) -> None:
        """Rows where `bad`; `text` is formatted with each row's entry of `values` (numpy/Arrow)."""

        def describe(i: int) -> str:
            return f"instance {_py(self.ids[i])!r}: " + text.format(*(_py(v[i]) for v in values))

        self.out.rows(check, self.file, bad, describe)


@dataclass(frozen=True)
class _Shard:
    split: str
    position: int
    count: int
    path: str
    rows: int
    bytes: int
    sha256: str


@dataclass(frozen=True)
class _Plan:
    """What the shard checks need from dataset.json, extracted and type-checked once."""

    length: int
    n_sensors: int
    n_classes: int | None
    tolerance: float
    max_gap: float
    lower: F64
    upper: F64
    random_split: bool
    scenes: bool
    split_rows: dict[str, int]
    shards: tuple[_Shard, ...]
    max_samples: int
    recordings: tuple[str, ...]


def _int(value: Any) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise TypeError(f"expected an integer, got {value!r}")
    return value


def _centre_distance(sensor: dict[str, Any], r: float) -> float:
    """Distance from the robot centre of the point r metres along the sensor's heading."""
    h = math.radians(float(sensor["heading_deg"]))
    return math.hypot(float(sensor["x"]) + r * math.cos(h), float(sensor["y"]) + r * math.sin(h))


def _shard(split: str, i: int, n: int, s: dict[str, Any]) -> _Shard:
    return _Shard(split, i, n, str(s["path"]), _int(s["rows"]), _int(s["bytes"]), str(s["sha256"]))


def _plan(meta: dict[str, Any]) -> _Plan:
    """Raises KeyError, TypeError or ValueError where dataset.json lacks what is needed."""
    sensors, splits = meta["profile"]["sensors"], meta["splits"]
    labels = meta.get("labels", {"kind": "continuous"})
    return _Plan(
        length=_int(meta["instance"]["length"]),
        n_sensors=len(sensors),
        n_classes=len(labels["classes"]) if labels["kind"] == "classes" else None,
        tolerance=float(meta["sync"]["tolerance_s"]),
        max_gap=float(meta["sync"]["max_gap_s"]),
        lower=np.array([_centre_distance(s, float(s["range_min"])) for s in sensors]),
        upper=np.array([_centre_distance(s, float(s["range_max"])) for s in sensors]),
        random_split=meta["split"]["method"] == "random",
        scenes="scene" in meta["fields"],
        split_rows={s: _int(splits[s]["rows"]) for s in SPLITS},
        shards=tuple(
            _shard(split, i, len(splits[split]["shards"]), s)
            for split in SPLITS
            for i, s in enumerate(splits[split]["shards"])
        ),
        max_samples=_int(meta["counts"]["accepted"]),
        recordings=tuple(sorted({str(s["recording"]) for s in meta["sources"]})),
    )


class _Folder(Protocol):
    """What the checks read of a dataset folder, local or behind a Location."""

    def read_text(self, rel: str) -> str:
        """A file's text (OSError or UnicodeDecodeError when missing or unreadable)."""
        ...

    def hash_files(self) -> dict[str, tuple[str, int]]:
        """{relative path: (sha256, bytes)} of every file but the checksum file, sorted."""
        ...

    def parquet(self, rel: str) -> pq.ParquetFile:
        """A shard to read in record batches (OSError or ArrowException when unreadable)."""
        ...


def _sha256(chunks: Iterable[bytes]) -> tuple[str, int]:
    h, size = hashlib.sha256(), 0
    for chunk in chunks:
        h.update(chunk)
        size += len(chunk)
    return h.hexdigest(), size


def _chunks(path: Path) -> Iterator[bytes]:
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            yield chunk


@dataclass(frozen=True)
class _LocalFolder:
    root: Path

    def read_text(self, rel: str) -> str:
        return (self.root / rel).read_text("utf-8")

    def hash_files(self) -> dict[str, tuple[str, int]]:
        out: dict[str, tuple[str, int]] = {}
        for path in sorted(self.root.rglob("*")):
            rel = path.relative_to(self.root).as_posix()
            if path.is_file() and rel != CHECKSUMS:
                out[rel] = _sha256(_chunks(path))
        return out

    def parquet(self, rel: str) -> pq.ParquetFile:
        return pq.ParquetFile(self.root / rel)


@dataclass(frozen=True)
class _RemoteFolder:
    root: Location

    def read_text(self, rel: str) -> str:
        return self.root.child(rel).read_text()

    def hash_files(self) -> dict[str, tuple[str, int]]:
        skip = {CHECKSUMS, *(HUB_FILES if "hf" in self.root.protocols else ())}
        return {
            rel: _sha256(self.root.child(rel).chunks())
            for rel in self.root.files()
            if rel not in skip
        }

    def parquet(self, rel: str) -> pq.ParquetFile:
        return pq.ParquetFile(pa.BufferReader(self.root.child(rel).read_bytes()))


def _load_meta(root: _Folder, out: _Collector) -> tuple[dict[str, Any] | None, bool]:
    """(dataset.json or None, whether its format is one this reader knows)."""
    try:
        meta = json.loads(root.read_text(DATASET_JSON), parse_constant=reject_json_constant)
    except StorageError:
        raise
    except (OSError, ValueError) as err:
        out.add(Check.METADATA, DATASET_JSON, f"missing or not valid JSON ({err})")
        return None, True
    if not isinstance(meta, dict):
        out.add(Check.METADATA, DATASET_JSON, "not a JSON object")
        return None, True
    try:
        check_format_version(meta, DATASET_JSON)
    except DatasetFormatError as err:
        out.add(Check.METADATA, DATASET_JSON, str(err).removeprefix(f"{DATASET_JSON}: "))
        return None, False
    for problem in schema_errors(meta):
        out.add(Check.METADATA, DATASET_JSON, f"invalid against dataset.schema.json: {problem}")
    return meta, True


def _check_checksums(root: _Folder, actual: dict[str, tuple[str, int]], out: _Collector) -> None:
    """checksums.sha256 is well-formed, lists exactly the other files, and every digest matches."""
    try:
        lines = root.read_text(CHECKSUMS).splitlines()
    except StorageError:
        raise
    except (OSError, UnicodeDecodeError) as err:
        out.add(Check.CHECKSUM, CHECKSUMS, f"missing or unreadable ({err})")
        return
    listed: dict[str, str] = {}
    for n, line in enumerate(lines, start=1):
        m = LINE_RE.fullmatch(line)
        if m is None or m.group(2) in listed or m.group(2) == CHECKSUMS:
            msg = f"line {n} is not '<sha256>  <path of another file>' or repeats a file"
            out.add(Check.CHECKSUM, CHECKSUMS, msg)
        else:
            listed[m.group(2)] = m.group(1).lower()
    for name in sorted(listed.keys() - actual.keys()):
        out.add(Check.CHECKSUM, name, f"listed in {CHECKSUMS} but missing")
    for name in sorted(actual.keys() - listed.keys()):
        out.add(Check.CHECKSUM, name, f"not listed in {CHECKSUMS}")
    for name in sorted(listed.keys() & actual.keys()):
        if listed[name] != actual[name][0]:
            out.add(Check.CHECKSUM, name, f"sha256 {actual[name][0]} does not match {CHECKSUMS}")


def _check_declared(plan: _Plan, actual: dict[str, tuple[str, int]], out: _Collector) -> None:
    """Rows per split, shard names, presence and sha256/bytes against dataset.json."""
    for split in SPLITS:
        total = sum(s.rows for s in plan.shards if s.split == split)
        if total != plan.split_rows[split]:
            msg = f"splits.{split}.rows is {plan.split_rows[split]}, its shards hold {total}"
            out.add(Check.ROWS, DATASET_JSON, msg)
    for s in plan.shards:
        name = f"data/{s.split}-{s.position:05d}-of-{s.count:05d}.parquet"
        if s.path != name:
            out.add(Check.SHARDS, s.path, f"shard {s.position} of {s.split} should be {name}")
        if s.path not in actual:
            out.add(Check.SHARDS, s.path, f"listed in {DATASET_JSON} but missing")
        elif actual[s.path] != (s.sha256, s.bytes):
            msg = f"sha256 / bytes {actual[s.path]} do not match {DATASET_JSON}"
            out.add(Check.CHECKSUM, s.path, msg)
    listed = {s.path for s in plan.shards}
    for name in sorted(actual):
        if name.startswith("data/") and name.endswith(".parquet") and name not in listed:
            out.add(Check.SHARDS, name, f"Parquet file not listed in {DATASET_JSON}")


def _check_schema(actual: pa.Schema, plan: _Plan, file: str, out: _Collector) -> bool:
    """Column names, types and nullability equal the schema dataset.json implies."""
    classes = plan.n_classes is not None
    want = arrow_schema(
        length=plan.length, n_sensors=plan.n_sensors, classes=classes, scenes=plan.scenes
    )
    if actual.names != want.names:
        out.add(Check.SCHEMA, file, f"columns {actual.names} differ from {want.names}")
        return False
    wrong = [(g, e) for g, e in zip(actual, want, strict=True) if not g.equals(e)]
    for got, exp in wrong:
        nulls = f"nullable={got.nullable}, expected {exp.nullable}"
        out.add(
            Check.SCHEMA, file, f"column {got.name} is {got.type}, expected {exp.type}; {nulls}"
        )
    return not wrong


def _values(col: Any, *shape: int) -> npt.NDArray[Any]:
    """A (nested) fixed-size-list column as one numpy array of `shape`."""
    for _ in shape[1:]:
        col = col.flatten()
    return np.asarray(col.to_numpy(zero_copy_only=False)).reshape(shape)


def _bits(values: npt.NDArray[Any]) -> U64:
    """The bit pattern of each value widened to uint64, so NaN compares equal to itself."""
    return values.view(f"u{values.dtype.itemsize}").astype(np.uint64)


def _first(mask: npt.NDArray[np.bool_], axis: int = 1) -> npt.NDArray[np.intp]:
    """Position of the first True along `axis` (0 where none)."""
    return np.asarray(np.argmax(mask, axis=axis), dtype=np.intp)


def _check_batch(batch: pa.RecordBatch, plan: _Plan, flag: _Rows) -> None:
    """Per-instance invariants of timestamps, time, sync bias, ranges, labels and domain."""
    k, n_t, n_s = batch.num_rows, plan.length, plan.n_sensors
    ts = _values(batch.column("timestamps"), k, n_t)
    step = np.diff(ts, axis=1)
    order = np.c_[~np.isfinite(ts[:, :1]), ~(step > 0) | ~np.isfinite(ts[:, 1:])]
    text = "timestamp at position {} is not finite or not after the previous one"
    flag.flag(Check.TIMESTAMPS, order.any(axis=1), text, _first(order))
    gap = (step > plan.max_gap + TIME_SLACK_S).any(axis=1) & ~order.any(axis=1)
    text = f"a step of {{:.6g}} s is above max_gap_s {plan.max_gap:g}"
    flag.flag(Check.TIMESTAMPS, gap, text, step.max(axis=1, initial=0.0))
    time = batch.column("time").to_numpy()
    flag.flag(Check.TIMESTAMPS, time != ts[:, -1], "time {!r} is not the newest timestamp", time)
    bias = np.abs(_values(batch.column("sync_bias"), k, n_t))
    # the writer decides on the stored float32 value, so the check is strict
    bad = ~(bias.astype(np.float64) < plan.tolerance)
    text = f"|sync_bias| {{!r}} at position {{}} is not below tolerance_s {plan.tolerance:g}"
    flag.flag(Check.SYNC_BIAS, bad.any(axis=1), text, bias[np.arange(k), _first(bad)], _first(bad))
    r = _values(batch.column("ranges"), k, n_t, n_s)
    lo, hi = plan.lower * (1 - RANGE_SLACK), plan.upper * (1 + RANGE_SLACK)
    bad = (~np.isfinite(r) | (r < lo) | (r > hi)).reshape(k, n_t * n_s)
    at = _first(bad)
    text = "range {!r} at position {} of sensor {} is not finite or not in [{:.6g}, {:.6g}] m"
    sensor = at % n_s
    values = (r.reshape(k, n_t * n_s)[np.arange(k), at], at // n_s, sensor)
    flag.flag(Check.RANGES, bad.any(axis=1), text, *values, plan.lower[sensor], plan.upper[sensor])
    if plan.n_classes is not None:
        a = _values(batch.column("action"), k, n_t)
        labels_ok = np.asarray(((a >= 0) & (a < plan.n_classes)).all(axis=1))
    else:
        both = [_values(batch.column(c), k, n_t) for c in ("linear", "angular")]
        labels_ok = np.asarray(np.isfinite(np.stack(both, axis=1)).all(axis=(1, 2)))
    flag.flag(Check.LABELS, ~labels_ok, "labels not finite or not a class index")
    dom = batch.column("domain")
    bad_dom = ~pc.is_in(dom, value_set=pa.array(DOMAINS)).to_numpy(zero_copy_only=False)
    flag.flag(Check.DOMAIN, bad_dom, f"domain {{!r}} is not one of {DOMAINS}", dom)


def _check_ids(batch: pa.RecordBatch, plan: _Plan, flag: _Rows) -> Bools:
    """instance_id == '{recording}/{end}', a recording of the sources, end a possible window end.

    Returns the rows whose window can be booked in the ledger.
    """
    rec, end = batch.column("recording"), batch.column("end")
    want = pc.binary_join_element_wise(rec, pc.cast(end, pa.string()), "/")
    id_ok = pc.equal(batch.column("instance_id"), want).to_numpy(zero_copy_only=False)
    e = end.to_numpy()
    end_ok: Bools = (e >= plan.length - 1) & (e < plan.max_samples)
    known = pc.is_in(rec, value_set=pa.array(plan.recordings, pa.string()))
    bad = ~id_ok | ~end_ok | ~known.to_numpy(zero_copy_only=False)
    limits = f"[{plan.length - 1}, {plan.max_samples})"
    text = "id should be {!r}, its recording one of the sources, its end {} in " + limits
    flag.flag(Check.IDS, bad, text, want, e)
    return end_ok


def _fingerprint(batch: pa.RecordBatch, plan: _Plan) -> tuple[U64, U64]:
    """(timestamp bits, a hash of every other per-sample value), each (rows, length).

    The hash is a sum of value bit patterns times distinct odd weights mod 2**64, so a change to
    any one value of a sample changes it.
    """
    k, n = batch.num_rows, plan.length
    labels = ["action"] if plan.n_classes is not None else ["linear", "angular"]
    parts = [_values(batch.column("ranges"), k, n, plan.n_sensors)]
    parts += [_values(batch.column(c), k, n)[:, :, None] for c in [*labels, "sync_bias"]]
    value, used = np.zeros((k, n), np.uint64), 0
    for part in parts:
        weights = np.arange(used, used + part.shape[2], dtype=np.uint64) * _MIX | np.uint64(1)
        value += _bits(part) @ weights
        used += part.shape[2]
    return _bits(_values(batch.column("timestamps"), k, n)), value


class _Recording:
    """Per raw sample of one recording: split bits, timestamp bits, value hash; ends seen."""

    def __init__(self) -> None:
        self.owner = np.zeros(0, np.uint8)
        self.time = np.zeros(0, np.uint64)
        self.value = np.zeros(0, np.uint64)
        self.ends = np.zeros(0, np.bool_)

    def reserve(self, n: int) -> None:
        if n > self.owner.size:
            extra = max(n, 2 * self.owner.size) - self.owner.size
            for name in ("owner", "time", "value", "ends"):
                arr = getattr(self, name)
                setattr(self, name, np.concatenate([arr, np.zeros(extra, arr.dtype)]))


class _Ledger:
    """Raw samples seen so far, per recording: for id uniqueness, leakage and consistency.

    Memory is a few bytes per raw sample, never per instance.
    """

    def __init__(self, length: int) -> None:
        self.recs: dict[str, _Recording] = {}
        self.offsets = np.arange(length, dtype=np.int64) - (length - 1)
        self.example: tuple[str, str] | None = None

    def book(
        self, batch: pa.RecordBatch, split: str, usable: Bools, plan: _Plan, flag: _Rows
    ) -> None:
        """Book a batch's windows; flag repeated ids and samples that disagree between windows."""
        k, length = batch.num_rows, self.offsets.size
        tbits, fp = _fingerprint(batch, plan)
        enc = pc.dictionary_encode(batch.column("recording"))
        codes, names = enc.indices.to_numpy(), enc.dictionary.to_pylist()
        end = batch.column("end").to_numpy()
        dup, differs = np.zeros(k, np.bool_), np.full(k, -1, np.int64)
        bit = np.uint8(SPLIT_BIT[split])
        for code, name in enumerate(names):
            rows = np.flatnonzero((codes == code) & usable)
            if not rows.size:
                continue
            rec, e = self.recs.setdefault(name, _Recording()), end[rows]
            rec.reserve(int(e.max()) + 1)
            repeated = rec.ends[e].copy()
            repeated[np.setdiff1d(np.arange(e.size), np.unique(e, return_index=True)[1])] = True
            dup[rows[repeated]] = True
            rec.ends[e] = True
            idx = (e[:, None] + self.offsets).ravel()
            t_new, v_new = tbits[rows].ravel(), fp[rows].ravel()
            before = rec.owner[idx]
            clash = np.flatnonzero(before & ~bit)
            if clash.size and self.example is None:
                j = int(clash[0])
                other = "+".join(s for s, b in SPLIT_BIT.items() if before[j] & b)
                where = f"instance {_py(flag.ids[int(rows[j // length])])!r}"
                self.example = (
                    flag.file,
                    f"sample {idx[j]} of {name!r} in {other} and {split} ({where})",
                )
            fresh = before == 0
            rec.time[idx[fresh]], rec.value[idx[fresh]] = t_new[fresh], v_new[fresh]
            rec.owner[idx] |= bit
            bad = ((rec.time[idx] != t_new) | (rec.value[idx] != v_new)).reshape(-1, length)
            hit = bad.any(axis=1)
            differs[rows[hit]] = idx.reshape(-1, length)[hit, _first(bad[hit])]
        flag.flag(Check.IDS, dup, "appears more than once in the dataset")
        text = "raw sample {} differs from another window holding it"
        flag.flag(Check.CONSISTENCY, differs >= 0, text, differs)

    def shared(self) -> tuple[int, dict[str, int]]:
        """Raw samples in two or more splits: total and per combination of splits."""
        combos = sum((np.bincount(r.owner, minlength=8) for r in self.recs.values()), np.zeros(8))
        named = {
            "+".join(s for s, b in SPLIT_BIT.items() if c & b): int(combos[c])
            for c in range(8)
            if bin(c).count("1") >= 2 and combos[c]
        }
        return sum(named.values()), named

    def covered(self, split: str) -> int:
        return sum(int(np.count_nonzero(r.owner & SPLIT_BIT[split])) for r in self.recs.values())


def _check_shard(
    root: _Folder, shard: _Shard, plan: _Plan, ledger: _Ledger, out: _Collector
) -> tuple[int | None, bool]:
    """(rows in the file or None if unreadable, whether all of its content was checked)."""
    try:
        pf = root.parquet(shard.path)
    except StorageError:
        raise
    except (OSError, pa.ArrowException) as err:
        out.add(Check.SCHEMA, shard.path, f"not a readable Parquet file ({err})")
        return None, False
    rows = int(pf.metadata.num_rows)
    if rows != shard.rows:
        out.add(Check.ROWS, shard.path, f"has {rows} rows, {DATASET_JSON} says {shard.rows}")
    if not _check_schema(pf.schema_arrow, plan, shard.path, out):
        return rows, False
    try:
        for batch in pf.iter_batches(batch_size=BATCH_ROWS):
            flag = _Rows(out, shard.path, batch.column("instance_id"))
            _check_batch(batch, plan, flag)
            ledger.book(batch, shard.split, _check_ids(batch, plan, flag), plan, flag)
    except StorageError:
        raise
    except (OSError, pa.ArrowException) as err:
        out.add(Check.SCHEMA, shard.path, f"data cannot be read ({err})")
        return rows, False
    return rows, True


def _check_shards(
    root: _Folder, plan: _Plan, hashed: dict[str, tuple[str, int]], ledger: _Ledger, out: _Collector
) -> tuple[dict[str, int | None], set[str], int]:
    """(rows per split, None where a shard is unreadable; splits not fully read; shards read)."""
    rows: dict[str, int | None] = dict.fromkeys(SPLITS, 0)
    partial: set[str] = set()
    checked = 0
    for shard in plan.shards:
        n, done = None, False
        if SHARD_RE.fullmatch(shard.path) and shard.path in hashed:
            n, done = _check_shard(root, shard, plan, ledger, out)
        current = rows[shard.split]
        rows[shard.split] = None if n is None or current is None else current + n
        checked += done
        if not done:
            partial.add(shard.split)
    return rows, partial, checked


def _check_counts(meta: dict[str, Any], rows: dict[str, int | None], out: _Collector) -> None:
    """counts.* against the rows found in the shards, and scans = accepted + rejected."""
    counts = meta["counts"]
    per = counts["instances_per_split"]
    for split, n in rows.items():
        if n is not None and per.get(split) != n:
            msg = f"counts.instances_per_split.{split} is {per.get(split)}, the split has {n} rows"
            out.add(Check.COUNTS, DATASET_JSON, msg)
    if counts["instances"] != sum(per.values()):
        msg = f"counts.instances {counts['instances']} != sum of instances_per_split"
        out.add(Check.COUNTS, DATASET_JSON, msg)
    rejected = sum(counts["rejected"].values())
    if counts["scans_read"] != counts["accepted"] + rejected:
        msg = f"counts.scans_read {counts['scans_read']} != accepted + rejected ({rejected})"
        out.add(Check.COUNTS, DATASET_JSON, msg)


def _check_leakage(plan: _Plan, ledger: _Ledger, out: _Collector) -> None:
    """No raw sample in two splits; only a warning for the paper's leaky 'random' method."""
    total, combos = ledger.shared()
    if total and ledger.example is not None:
        file, example = ledger.example
        msg = f"{total} raw samples are in more than one split {combos}, e.g. {example}"
        if plan.random_split:
            msg += "; expected with split method 'random' (the paper's leaky protocol)"
        out.add(Check.LEAKAGE, file, msg, Severity.WARNING if plan.random_split else Severity.ERROR)


def _check_statistics(meta: dict[str, Any], ledger: _Ledger, out: _Collector) -> None:
    """The train statistics count the distinct samples the train split covers."""
    stated, covered = meta["statistics"]["ranges"]["count"], ledger.covered("train")
    if stated != covered:
        msg = f"statistics.ranges.count is {stated}, the train split covers {covered} samples"
        out.add(Check.STATISTICS, DATASET_JSON, msg)


def _guarded(out: _Collector, check: Check, fn: Callable[[], None]) -> None:
    """Run a check on dataset.json values that the schema may not have vouched for."""
    try:
        fn()
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        out.add(check, DATASET_JSON, f"cannot be checked: malformed dataset.json ({err!r})")


def validate_dataset(root: Path | Location) -> ValidationReport:
    """Check every file of a dataset folder (a local Path, or a Location read in place),
    collecting all findings rather than stopping.

    Failures of the store itself (unreachable, no credentials) raise StorageError rather than
    becoming findings.
    """
    out = _Collector()
    folder: _Folder
    if isinstance(root, Location) and root.local_path is not None:
        root = root.local_path
    if isinstance(root, Location):
        root.forget()
        folder = _RemoteFolder(root)
    else:
        root = Path(root)
        if not root.is_dir():
            out.add(Check.METADATA, str(root), "not a folder")
            return ValidationReport(root, out.close(), Summary(dict.fromkeys(SPLITS, 0), 0, 0, 0))
        folder = _LocalFolder(root)
    meta, known = _load_meta(folder, out)
    hashed = folder.hash_files() if known else {}
    if known:
        _check_checksums(folder, hashed, out)
        for name in (n for n in REQUIRED if n not in hashed):
            out.add(Check.LAYOUT, name, "missing: every dataset folder has one")
    plan: _Plan | None = None
    if meta is not None:
        try:
            plan = _plan(meta)
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            out.add(Check.METADATA, DATASET_JSON, f"lacks what the shard checks need ({err!r})")
    rows: dict[str, int | None] = dict.fromkeys(SPLITS, 0)
    checked, ledger = 0, _Ledger(1)
    if meta is not None and plan is not None:
        _check_declared(plan, hashed, out)
        ledger = _Ledger(plan.length)
        rows, partial, checked = _check_shards(folder, plan, hashed, ledger, out)
        _check_leakage(plan, ledger, out)
        _guarded(out, Check.COUNTS, lambda: _check_counts(meta, rows, out))
        if "train" not in partial:
            _guarded(out, Check.STATISTICS, lambda: _check_statistics(meta, ledger, out))
    per_split = {s: n or 0 for s, n in rows.items()}
    size = sum(n for _, n in hashed.values())
    return ValidationReport(
        root, out.close(), Summary(per_split, checked, size, ledger.shared()[0])
    )

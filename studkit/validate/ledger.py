"""The ledger of raw samples: which splits hold each sample of each recording, its timestamp and a
hash of its values, booked from every window that holds it.

From it come repeated instance ids, windows that disagree on a shared sample (consistency), raw
samples in two splits (leakage) and the samples the train split covers (statistics). Memory is a
few bytes per raw sample, never per instance.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from studkit.constants import SPLITS
from studkit.validate.columns import U64, _bits, _first, _values
from studkit.validate.metadata import _Plan
from studkit.validate.report import Bools, Check, Severity, _Collector, _py, _Rows

SPLIT_BIT = {s: 1 << i for i, s in enumerate(SPLITS)}
_MIX = np.uint64(0x9E3779B97F4A7C15)


def _split_names(bits: int) -> str:
    """The splits whose bit is set in `bits`, joined by '+'."""
    return "+".join(s for s, b in SPLIT_BIT.items() if bits & b)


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
                other = _split_names(int(before[j]))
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
            _split_names(c): int(combos[c])
            for c in range(8)
            if bin(c).count("1") >= 2 and combos[c]
        }
        return sum(named.values()), named

    def covered(self, split: str) -> int:
        return sum(int(np.count_nonzero(r.owner & SPLIT_BIT[split])) for r in self.recs.values())


def _check_leakage(plan: _Plan, ledger: _Ledger, out: _Collector) -> None:
    """No raw sample in two splits; only a warning for the paper's leaky 'random' method."""
    total, combos = ledger.shared()
    if total and ledger.example is not None:
        file, example = ledger.example
        msg = f"{total} raw samples are in more than one split {combos}, e.g. {example}"
        if plan.random_split:
            msg += "; expected with split method 'random' (the paper's leaky protocol)"
        out.add(Check.LEAKAGE, file, msg, Severity.WARNING if plan.random_split else Severity.ERROR)

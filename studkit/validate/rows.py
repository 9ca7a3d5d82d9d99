"""Per-instance invariants of one record batch, vectorised with numpy: timestamps and time, sync
bias, ranges within the profile's bounds, labels, domain, and instance ids.

Each bad row is one finding 'instance ID: ...' through the collector's cap (:class:`_Rows`).
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from studkit.validate.columns import _first, _values
from studkit.validate.metadata import _Plan
from studkit.validate.report import Bools, Check, _Rows

TIME_SLACK_S = 1e-9
RANGE_SLACK = 1e-5
"""Relative slack on the range bounds: the writer clamps to float32-rounded bounds."""
DOMAINS = ("real", "sim")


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

"""What `studkit.load` reads of one split before any shard: dataset.json and checksums.sha256.

The sensor count, the train split's per-sensor statistics (for `normalize="standard"`), the
split's shards as :class:`~studkit.format.shardfile.ShardFile` s, and for a dataset behind a URL
its checksums.sha256, which must list every shard of the split with the digest dataset.json
gives it. Each is checked here, so that a damaged dataset is refused when it is opened, in one
line naming the file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from studkit.errors import DatasetFormatError
from studkit.format.checksums import parse_checksums
from studkit.format.layout import CHECKSUMS, DATASET_JSON, Layout
from studkit.format.shardfile import ShardFile
from studkit.store import Location, shown

__all__ = ["remote_checksums", "sensor_count", "split_shards", "train_statistics"]


def sensor_count(meta: dict[str, Any], root: str) -> int:
    """Sensors per sample: fields.ranges' shape, which must agree with the profile's sensors."""
    shape = meta.get("fields", {}).get("ranges", {}).get("shape")
    sensors = meta.get("profile", {}).get("sensors", [])
    if isinstance(shape, list) and len(shape) == 2:
        n = int(shape[1])
        if sensors and len(sensors) != n:
            msg = (
                f"{root}/{DATASET_JSON}: fields.ranges has {n} sensors but the profile "
                f"lists {len(sensors)}"
            )
            raise DatasetFormatError(msg)
        return n
    if sensors:
        return len(sensors)
    msg = (
        f"{root}/{DATASET_JSON}: cannot tell the sensor count (no fields.ranges shape, no sensors)"
    )
    raise DatasetFormatError(msg)


def train_statistics(
    meta: dict[str, Any], n: int, where: str
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The train split's per-sensor ranges (mean, std), which `normalize="standard"` needs."""
    stats = meta.get("statistics", {}).get("ranges", {})
    mean, std = stats.get("mean"), stats.get("std")
    ok = all(
        isinstance(v, list) and len(v) == n and all(isinstance(e, int | float) for e in v)
        for v in (mean, std)
    )
    if not ok:
        msg = (
            f"{where}/{DATASET_JSON}: no per-sensor train statistics.ranges mean/std for "
            f"{n} sensors (is the train split empty?); use normalize='paper' or None"
        )
        raise DatasetFormatError(msg)
    return tuple(float(v) for v in mean), tuple(float(v) for v in std)


def split_shards(
    root: Path | Location, meta: dict[str, Any], split: str, checksums: dict[str, str] | None
) -> list[ShardFile]:
    """The split's shards, whose rows must add up to the split's; for a remote dataset each
    with its line of checksums.sha256."""
    block = meta["splits"][split]
    rows = [int(s["rows"]) for s in block["shards"]]
    if sum(rows) != int(block["rows"]):
        msg = (
            f"{shown(root)}/{DATASET_JSON}: split {split!r} has {block['rows']} rows but "
            f"its shards list {sum(rows)}"
        )
        raise DatasetFormatError(msg)
    out = []
    for s in block["shards"]:
        rel = str(s["path"])
        if isinstance(root, Location):
            assert checksums is not None
            out.append(ShardFile(root.child(rel), int(s["rows"]), int(s["bytes"]), checksums[rel]))
        else:
            out.append(ShardFile(Layout(root).shard(rel), int(s["rows"]), int(s["bytes"])))
    return out


def remote_checksums(root: Location, meta: dict[str, Any], split: str) -> dict[str, str]:
    """checksums.sha256 of a remote dataset, which must list each shard of `split` with the
    sha256 dataset.json gives it."""
    where = root.child(CHECKSUMS)
    try:
        listed = parse_checksums(where.read_text(), where.url)
    except FileNotFoundError as err:
        msg = f"{where.url}: missing; the dataset is incomplete: publish or convert it again"
        raise DatasetFormatError(msg) from err
    except (ValueError, UnicodeDecodeError) as err:
        msg = f"{where.url}: not a checksum file ({err}); the dataset is damaged"
        raise DatasetFormatError(msg) from err
    for s in meta["splits"][split]["shards"]:
        rel, digest = str(s["path"]), str(s["sha256"])
        if listed.get(rel) != digest:
            got = "does not list it" if rel not in listed else f"says {listed[rel][:16]}..."
            msg = (
                f"{where.url}: {got} for {rel}, dataset.json says {digest[:16]}...; the dataset "
                "is damaged or half-replaced: publish or convert it again"
            )
            raise DatasetFormatError(msg)
    return listed

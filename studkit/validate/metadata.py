"""dataset.json: parsed and checked against its format version and JSON schema, then reduced to
the :class:`_Plan` the file and shard checks work from.

The plan is extracted and type-checked once, so the later checks need not guard every lookup;
a dataset.json that lacks what the plan needs is one finding, and the shards go unchecked.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from studkit.constants import SPLITS
from studkit.errors import DatasetFormatError, StorageError
from studkit.format.metadata import check_format_version, reject_json_constant, schema_errors
from studkit.validate.folder import DATASET_JSON, _Folder
from studkit.validate.report import Check, _Collector

F64 = npt.NDArray[np.float64]

MALFORMED = (KeyError, TypeError, ValueError, AttributeError)
"""What reading dataset.json values that the schema may not have vouched for can raise."""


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

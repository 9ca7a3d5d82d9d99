"""The Arrow schema of a shard and the field descriptions dataset.json carries."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pyarrow as pa

LABEL_COLUMNS_CONTINUOUS = ("linear", "angular")
LABEL_COLUMN_CLASSES = "action"


@dataclass(frozen=True)
class ShardSpec:
    """What decides a shard's columns: instance length, sensors, class labels, scene tags."""

    length: int
    n_sensors: int
    classes: bool = False
    scenes: bool = False

    def schema(self) -> pa.Schema:
        return arrow_schema(
            length=self.length, n_sensors=self.n_sensors, classes=self.classes, scenes=self.scenes
        )


def arrow_schema(
    *, length: int, n_sensors: int, classes: bool = False, scenes: bool = False
) -> pa.Schema:
    """Columns of one shard: one row per instance (SPEC.md section 4)."""
    f32 = pa.list_(pa.float32(), length)
    fields = [
        pa.field("instance_id", pa.string(), nullable=False),
        pa.field("recording", pa.string(), nullable=False),
        pa.field("segment", pa.int32(), nullable=False),
        pa.field("end", pa.int64(), nullable=False),
        pa.field("time", pa.float64(), nullable=False),
        pa.field("timestamps", pa.list_(pa.float64(), length), nullable=False),
        pa.field("ranges", pa.list_(pa.list_(pa.float32(), n_sensors), length), nullable=False),
    ]
    if classes:
        fields.append(pa.field(LABEL_COLUMN_CLASSES, pa.list_(pa.int8(), length), nullable=False))
    else:
        fields += [pa.field(c, f32, nullable=False) for c in LABEL_COLUMNS_CONTINUOUS]
    fields += [
        pa.field("sync_bias", f32, nullable=False),
        pa.field("domain", pa.string(), nullable=False),
    ]
    if scenes:
        fields.append(pa.field("scene", pa.string(), nullable=False))
    return pa.schema(fields)


def field_descriptions(
    *,
    length: int,
    n_sensors: int,
    classes: bool = False,
    scenes: bool = False,
    linear_unit: str = "m/s",
    angular_unit: str = "rad/s",
) -> dict[str, dict[str, Any]]:
    """dtype, shape, unit, axes and meaning of every column."""

    def d(
        dtype: str, shape: list[int], unit: str | None, axes: list[str], text: str
    ) -> dict[str, Any]:
        return {"dtype": dtype, "shape": shape, "unit": unit, "axes": axes, "description": text}

    out = {
        "instance_id": d("string", [], None, [], "'{recording}/{end}', unique in the dataset"),
        "recording": d("string", [], None, [], "recording the instance comes from"),
        "segment": d("int32", [], None, [], "segment number within the recording"),
        "end": d(
            "int64",
            [],
            None,
            [],
            "index of the newest sample among the recording's accepted samples",
        ),
        "time": d("float64", [], "s", [], "time of the newest sample"),
        "timestamps": d("float64", [length], "s", ["time"], "time of each sample, oldest first"),
        "ranges": d(
            "float32",
            [length, n_sensors],
            "m",
            ["time", "sensor"],
            "distance from the robot centre to each sensor's echo (paper Eq. 1), clamped to bounds",
        ),
    }
    if classes:
        out["action"] = d("int8", [length], None, ["time"], "class index into dataset.json classes")
    else:
        out["linear"] = d(
            "float32", [length], linear_unit, ["time"], "commanded linear velocity (linear.x)"
        )
        out["angular"] = d(
            "float32", [length], angular_unit, ["time"], "commanded angular velocity (angular.z)"
        )
    out["sync_bias"] = d("float32", [length], "s", ["time"], "t_scan - t_command, signed")
    out["domain"] = d("string", [], None, [], "'real' or 'sim'")
    if scenes:
        out["scene"] = d("string", [], None, [], "scene of the newest sample ('' when untagged)")
    return out

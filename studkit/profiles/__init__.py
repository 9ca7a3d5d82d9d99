"""Robot profiles: one robot's range sensors, topics and label kind, shipped as TOML.

A profile is read from `studkit/profiles/NAME.toml` or from a user's file, validated against
`schemas/profile.schema.json`, and frozen into a :class:`Profile`.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field, replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import numpy.typing as npt

from studkit.errors import ProfileError

__all__ = ["Profile", "Sensor", "builtin_profiles", "load_profile", "normalise_msgtype"]


def normalise_msgtype(msgtype: str) -> str:
    """`sensor_msgs/PointCloud` and `sensor_msgs/msg/PointCloud` name the same type."""
    pkg, _, rest = msgtype.partition("/")
    rest = rest.removeprefix("msg/")
    return f"{pkg}/msg/{rest}"


@dataclass(frozen=True)
class Sensor:
    """One range transducer: mounting pose in the robot frame and its range."""

    name: str
    x: float
    y: float
    heading_deg: float
    range_min: float
    range_max: float

    def centre_distance(self, r: float) -> float:
        """Distance from the robot centre of the point `r` metres along the sensor's heading."""
        h = math.radians(self.heading_deg)
        return math.hypot(self.x + r * math.cos(h), self.y + r * math.sin(h))


@dataclass(frozen=True)
class Profile:
    """A validated robot profile (SPEC.md section 1)."""

    name: str
    rate_hz: float
    sensors: tuple[Sensor, ...]
    sonar_topic: str
    sonar_type: str
    cmd_topic: str
    cmd_type: str
    label_kind: str = "continuous"
    classes: tuple[str, ...] = ()
    description: str = ""
    units: dict[str, str] = field(default_factory=dict)

    @property
    def n_sensors(self) -> int:
        return len(self.sensors)

    @property
    def has_topics(self) -> bool:
        """False for a profile of tabular sources only (no `[topics]` table; topics are "")."""
        return bool(self.sonar_topic or self.cmd_topic)

    @property
    def lower_bounds(self) -> npt.NDArray[np.float32]:
        """Per-sensor lower bound of a centre distance: range_min along the heading."""
        return np.array([s.centre_distance(s.range_min) for s in self.sensors], dtype=np.float32)

    @property
    def upper_bounds(self) -> npt.NDArray[np.float32]:
        """Per-sensor upper bound of a centre distance: range_max along the heading."""
        return np.array([s.centre_distance(s.range_max) for s in self.sensors], dtype=np.float32)

    def with_topics(self, *, sonar: str | None = None, cmd: str | None = None) -> Profile:
        """The same profile reading other topic names."""
        return replace(
            self,
            sonar_topic=sonar or self.sonar_topic,
            cmd_topic=cmd or self.cmd_topic,
        )

    def to_dict(self) -> dict[str, Any]:
        """The profile as its TOML/JSON object (what dataset.json embeds)."""
        labels: dict[str, Any] = {"kind": self.label_kind}
        if self.classes:
            labels["classes"] = list(self.classes)
        topics = {
            "sonar": self.sonar_topic,
            "sonar_type": self.sonar_type,
            "cmd": self.cmd_topic,
            "cmd_type": self.cmd_type,
        }
        return {
            "name": self.name,
            "description": self.description,
            "rate_hz": self.rate_hz,
            "units": dict(self.units),
            **({"topics": topics} if self.has_topics else {}),
            "labels": labels,
            "sensors": [
                {
                    "name": s.name,
                    "x": s.x,
                    "y": s.y,
                    "heading_deg": s.heading_deg,
                    "range_min": s.range_min,
                    "range_max": s.range_max,
                }
                for s in self.sensors
            ],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, origin: str = "<profile>") -> Profile:
        """Validate `data` against the profile schema and build a Profile."""
        errors = sorted(_validator().iter_errors(data), key=lambda e: list(e.absolute_path))
        if errors:
            err = errors[0]
            where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
            msg = f"{origin}: invalid profile at {where}: {err.message}"
            raise ProfileError(msg)
        sensors = tuple(Sensor(**s) for s in data["sensors"])
        for s in sensors:
            if s.range_min >= s.range_max:
                msg = f"{origin}: sensor {s.name}: range_min must be below range_max"
                raise ProfileError(msg)
        topics = data.get("topics")
        labels = data["labels"]
        return cls(
            name=data["name"],
            description=data.get("description", ""),
            rate_hz=float(data["rate_hz"]),
            sensors=sensors,
            sonar_topic=topics["sonar"] if topics else "",
            sonar_type=normalise_msgtype(topics["sonar_type"]) if topics else "",
            cmd_topic=topics["cmd"] if topics else "",
            cmd_type=normalise_msgtype(topics["cmd_type"]) if topics else "",
            label_kind=labels["kind"],
            classes=tuple(labels.get("classes", ())),
            units=dict(data["units"]),
        )


@cache
def _validator() -> jsonschema.Draft202012Validator:
    schema = json.loads(
        resources.files("studkit").joinpath("schemas/profile.schema.json").read_text("utf-8")
    )
    return jsonschema.Draft202012Validator(schema)


def builtin_profiles() -> list[str]:
    """Names of the profiles shipped in the package."""
    folder = resources.files("studkit.profiles")
    return sorted(
        p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml")
    )


def load_profile(name_or_path: str | Path) -> Profile:
    """A built-in profile by name (`p3dx`) or a user's TOML file by path."""
    text: str
    origin = str(name_or_path)
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            msg = f"{path}: profile file not found"
            raise ProfileError(msg)
        text = path.read_text("utf-8")
    else:
        if str(name_or_path) not in builtin_profiles():
            known = ", ".join(builtin_profiles())
            msg = (
                f"unknown profile {name_or_path!r}; built-in profiles: {known}, "
                "or pass a .toml file"
            )
            raise ProfileError(msg)
        text = (
            resources.files("studkit.profiles").joinpath(f"{name_or_path}.toml").read_text("utf-8")
        )
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        msg = f"{origin}: not valid TOML: {err}"
        raise ProfileError(msg) from err
    return Profile.from_dict(data, origin=origin)

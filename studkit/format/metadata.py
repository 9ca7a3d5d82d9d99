"""dataset.json: build it, write it reproducibly, read it back with its schema and format checks."""

from __future__ import annotations

import datetime as dt
import json
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema

from studkit.constants import FORMAT_NAME, FORMAT_VERSION, source_date_epoch
from studkit.errors import DatasetFormatError
from studkit.store import Location

SUPPORTED_MAJOR = int(FORMAT_VERSION.split(".")[0])


@cache
def dataset_validator() -> jsonschema.Draft202012Validator:
    text = resources.files("studkit").joinpath("schemas/dataset.schema.json").read_text("utf-8")
    return jsonschema.Draft202012Validator(
        json.loads(text), format_checker=jsonschema.Draft202012Validator.FORMAT_CHECKER
    )


def schema_errors(meta: dict[str, Any]) -> list[str]:
    """Every violation of the dataset.json schema, as 'path: message'."""
    out = []
    for err in sorted(dataset_validator().iter_errors(meta), key=lambda e: list(e.absolute_path)):
        where = "/".join(str(p) for p in err.absolute_path) or "(top level)"
        out.append(f"{where}: {err.message}")
    return out


def created_timestamp() -> str:
    """ISO time for dataset.json: `$SOURCE_DATE_EPOCH` when set (reproducible), else now."""
    epoch = source_date_epoch()
    when = (
        dt.datetime.fromtimestamp(epoch, tz=dt.UTC)
        if epoch is not None
        else dt.datetime.now(dt.UTC)
    )
    return when.replace(microsecond=0).isoformat().replace("+00:00", "Z")


def format_block() -> dict[str, str]:
    return {"name": FORMAT_NAME, "version": FORMAT_VERSION}


def dump_json(data: dict[str, Any], path: Path) -> None:
    """Stable JSON: sorted keys are not used, insertion order is the document's order."""
    path.write_text(json.dumps(data, indent=2, ensure_ascii=False, allow_nan=False) + "\n", "utf-8")


def check_format_version(meta: dict[str, Any], where: str) -> None:
    fmt = meta.get("format")
    if not isinstance(fmt, dict) or fmt.get("name") != FORMAT_NAME:
        msg = f"{where}: not a studkit dataset (dataset.json has no format '{FORMAT_NAME}')"
        raise DatasetFormatError(msg)
    version = str(fmt.get("version", ""))
    major = version.split(".", maxsplit=1)[0]
    if not major.isdigit() or int(major) != SUPPORTED_MAJOR:
        msg = (
            f"{where}: format version {version} is not readable by studkit, which reads "
            f"{SUPPORTED_MAJOR}.x; upgrade studkit or convert the recordings again"
        )
        raise DatasetFormatError(msg)


def reject_json_constant(name: str) -> Any:
    """`json.loads(parse_constant=...)` hook: NaN and Infinity are not JSON."""
    msg = f"{name} is not allowed in dataset.json"
    raise ValueError(msg)


def read_metadata(root: Path | Location, *, validate: bool = True) -> dict[str, Any]:
    """dataset.json of a dataset folder (local, or behind a Location), checked for format
    version (and schema if asked)."""
    if isinstance(root, Location):
        where = root.child("dataset.json")
        try:
            text = where.read_bytes()
        except FileNotFoundError as err:
            msg = f"{root.url}: no dataset.json; not a studkit dataset folder"
            raise DatasetFormatError(msg) from err
        return parse_metadata(text, where.url, validate=validate)
    path = root / "dataset.json"
    if not path.is_file():
        msg = f"{root}: no dataset.json; not a studkit dataset folder"
        raise DatasetFormatError(msg)
    return parse_metadata(path.read_bytes(), str(path), validate=validate)


def parse_metadata(data: bytes, where: str, *, validate: bool = True) -> dict[str, Any]:
    """dataset.json's bytes as a dict, checked for format version (and schema if asked);
    `where` names the file in messages."""
    try:
        meta = json.loads(data.decode("utf-8"), parse_constant=reject_json_constant)
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as err:
        msg = f"{where}: not valid JSON ({err}); the dataset is damaged, convert it again"
        raise DatasetFormatError(msg) from err
    if not isinstance(meta, dict):
        msg = f"{where}: not a JSON object; not a studkit dataset"
        raise DatasetFormatError(msg)
    check_format_version(meta, where)
    if validate and (errors := schema_errors(meta)):
        msg = f"{where}: invalid against schemas/dataset.schema.json: {errors[0]}"
        raise DatasetFormatError(msg)
    return meta

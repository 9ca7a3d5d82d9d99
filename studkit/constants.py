"""Environment variables and fixed names, read once here; everything else refers to these."""

from __future__ import annotations

import os
from pathlib import Path

FORMAT_NAME = "studkit-dst"
FORMAT_VERSION = "1.0"
"""Major.minor of the on-disk format. A reader refuses an unknown major."""

SPLITS: tuple[str, ...] = ("train", "validation", "test")


def studkit_home() -> Path:
    """`$STUDKIT_HOME`, default `~/.cache/studkit`: where named datasets live."""
    env = os.environ.get("STUDKIT_HOME")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "studkit"


def source_date_epoch() -> int | None:
    """`$SOURCE_DATE_EPOCH` as an int, for reproducible timestamps in dataset.json."""
    env = os.environ.get("SOURCE_DATE_EPOCH")
    return int(env) if env else None


DEFAULT_HUB_ENDPOINT = "https://huggingface.co"


def hub_endpoint() -> str:
    """`$HF_ENDPOINT` (as `huggingface_hub` reads it), default the Hugging Face Hub."""
    return (os.environ.get("HF_ENDPOINT") or DEFAULT_HUB_ENDPOINT).rstrip("/")


def hub_token() -> str | None:
    """`$HF_TOKEN` when set; else None and the client falls back to its stored login."""
    return os.environ.get("HF_TOKEN") or None

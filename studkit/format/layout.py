"""Where each file of a dataset lives: the path templates, in one place."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

DATASET_JSON = "dataset.json"
CARD = "README.md"
REPORT = "report.json"
CHECKSUMS = "checksums.sha256"
DATA_DIR = "data"


def shard_name(split: str, index: int, count: int) -> str:
    """`data/{split}-{i:05d}-of-{n:05d}.parquet`, the Hugging Face naming."""
    return f"{DATA_DIR}/{split}-{index:05d}-of-{count:05d}.parquet"


@dataclass(frozen=True)
class Layout:
    """The files of one dataset folder."""

    root: Path

    @property
    def dataset_json(self) -> Path:
        return self.root / DATASET_JSON

    @property
    def card(self) -> Path:
        return self.root / CARD

    @property
    def report(self) -> Path:
        return self.root / REPORT

    @property
    def checksums(self) -> Path:
        return self.root / CHECKSUMS

    @property
    def data(self) -> Path:
        return self.root / DATA_DIR

    def shard(self, relpath: str) -> Path:
        return self.root / relpath

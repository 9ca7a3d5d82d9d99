"""Assign instances to train / validation / test (SPEC.md section 5).

`block`: consecutive instances of a segment form blocks; each block draws its split from a seeded
hash of (seed, recording, segment, block), so a block's split never depends on other recordings.
Instances whose window would share a raw sample with an instance of another split are dropped,
earlier blocks winning. `recording`: whole recordings, by a seeded shuffle of their names.
`random`: the paper's protocol, a seeded shuffle of all instances (windows leak across splits).
"""

from __future__ import annotations

import enum
import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from studkit.constants import SPLITS
from studkit.errors import UsageError
from studkit.instances import Instances

I8 = npt.NDArray[np.int8]
DROPPED = -1
DEFAULT_RATIOS = (0.8, 0.1, 0.1)
DEFAULT_BLOCK = 600


class SplitMethod(enum.StrEnum):
    BLOCK = "block"
    RECORDING = "recording"
    RANDOM = "random"


@dataclass(frozen=True)
class SplitSettings:
    method: SplitMethod = SplitMethod.BLOCK
    seed: int = 0
    ratios: tuple[float, float, float] = DEFAULT_RATIOS
    block_size: int = DEFAULT_BLOCK

    def __post_init__(self) -> None:
        if len(self.ratios) != 3 or any(r < 0 for r in self.ratios) or sum(self.ratios) <= 0:
            msg = (
                "--ratios needs three non-negative numbers (train, validation, test), "
                f"got {self.ratios}"
            )
            raise UsageError(msg)
        if abs(sum(self.ratios) - 1.0) > 1e-6:
            msg = f"--ratios must sum to 1, got {self.ratios} (sum {sum(self.ratios):g})"
            raise UsageError(msg)
        if self.block_size < 1:
            msg = f"--block-size must be at least 1, got {self.block_size}"
            raise UsageError(msg)


def _unit(key: str) -> float:
    """A stable uniform number in [0, 1) from a string."""
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "big") / 2.0**64


def _by_ratio(u: npt.NDArray[np.float64], ratios: Sequence[float]) -> I8:
    edges = np.cumsum(ratios)[:-1]
    return np.searchsorted(edges, u, side="right").astype(np.int8)


def _cut(n: int, ratios: Sequence[float]) -> I8:
    """Split labels for n ordered items: the first round(r0 * n) train, and so on."""
    bounds = np.round(np.cumsum(ratios) * n).astype(np.int64)
    return np.searchsorted(bounds, np.arange(n), side="right").astype(np.int8)


def _purge(inst: Instances, labels: I8) -> I8:
    """Drop instances whose window shares a sample with a kept instance of another split."""
    n_splits = len(SPLITS)
    others = [[k for k in range(n_splits) if k != s] for s in range(n_splits)]
    last_end = [-1] * n_splits
    lab = labels.tolist()
    ends = inst.end.tolist()
    for i, (s, end) in enumerate(zip(lab, ends, strict=True)):
        start = end - (inst.length - 1)
        for k in others[s]:
            if last_end[k] >= start:
                lab[i] = DROPPED
                break
        else:
            last_end[s] = end
    return np.array(lab, dtype=np.int8)


def _block_labels(inst: Instances, settings: SplitSettings) -> I8:
    labels = np.zeros(len(inst), dtype=np.int8)
    if not len(inst):
        return labels
    seg_start = np.r_[0, np.flatnonzero(np.diff(inst.segment)) + 1]
    position = np.arange(len(inst)) - np.repeat(seg_start, np.diff(np.r_[seg_start, len(inst)]))
    block = position // settings.block_size
    # One draw per (segment, block), spread back over that block's instances.
    pairs, inverse = np.unique(
        np.stack([inst.segment.astype(np.int64), block.astype(np.int64)], axis=1),
        axis=0,
        return_inverse=True,
    )
    draw = np.array([_unit(f"{settings.seed}/{inst.recording}/{s}/{b}") for s, b in pairs.tolist()])
    u = draw[inverse.reshape(-1)]
    labels = _by_ratio(u, settings.ratios)
    return _purge(inst, labels)


def assign_splits(recordings: Sequence[Instances], settings: SplitSettings) -> list[I8]:
    """Split label (0 train, 1 validation, 2 test, -1 dropped) of every instance, per recording."""
    if settings.method is SplitMethod.BLOCK:
        return [_block_labels(inst, settings) for inst in recordings]
    rng = np.random.default_rng(settings.seed)
    if settings.method is SplitMethod.RECORDING:
        order = sorted(range(len(recordings)), key=lambda i: recordings[i].recording)
        perm = rng.permutation(len(order))
        cut = _cut(len(order), settings.ratios)
        label_of = {order[int(p)]: int(cut[k]) for k, p in enumerate(perm)}
        return [np.full(len(inst), label_of[i], dtype=np.int8) for i, inst in enumerate(recordings)]
    sizes = [len(inst) for inst in recordings]
    total = sum(sizes)
    labels = np.empty(total, dtype=np.int8)
    labels[rng.permutation(total)] = _cut(total, settings.ratios)
    return list(np.split(labels, np.cumsum(sizes)[:-1])) if recordings else []

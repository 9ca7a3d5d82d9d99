"""Dataset instances as the paper draws them: Fig. 4 (2-D) and Fig. 5 (3-D).

2-D: an instance's 48 samples as a time x sensor image (oldest sample at the top), its angular
velocity at each sample beside it. 3-D: the newest 36 samples cut into three 12-sample slices
(the `3d` view's channels, oldest first), stacked along a time-index axis. Instances are read
whole from the Parquet shards (the views keep only the newest samples).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.parquet as pq

from studkit.errors import DatasetFormatError, UsageError
from studkit.format.layout import Layout
from studkit.format.metadata import read_metadata
from studkit.loader import resolve_dataset
from studkit.plotting import pyplot, save_png
from studkit.profiles import Profile

__all__ = ["InstanceRows", "PlotView", "plot_instances", "read_instances"]

SLICE = 12
SLICES = 3


class PlotView(enum.StrEnum):
    TWO_D = "2d"
    THREE_D = "3d"


@dataclass(frozen=True, eq=False)
class InstanceRows:
    """Some instances of a dataset, whole: (K, L, n) ranges and (K, L) labels."""

    dataset: str
    ids: list[str]
    splits: list[str]
    ranges: npt.NDArray[np.float32]
    labels: npt.NDArray[np.float32]
    label: str
    """What `labels` holds: 'angular' (rad/s) or 'action' (class index)."""
    upper: float
    """Largest sensor bound (m), the top of the colour scale."""


def _shards(root: Path, meta: dict[str, Any]) -> list[tuple[str, Path, int]]:
    layout = Layout(root)
    return [
        (split, layout.shard(s["path"]), int(s["rows"]))
        for split, block in meta["splits"].items()
        for s in block["shards"]
    ]


def _read(path: Path, columns: list[str]) -> pa.Table:
    try:
        return pq.read_table(path, columns=columns)
    except (pa.ArrowException, OSError) as err:
        raise DatasetFormatError(f"{path}: cannot read the shard ({err})") from err


def read_instances(
    source: str | Path,
    *,
    ids: list[str] | None = None,
    random: int | None = None,
    seed: int = 0,
) -> InstanceRows:
    """The instances named by `ids`, or `random` of them drawn with `seed` (over all splits)."""
    root = resolve_dataset(source)
    meta = read_metadata(root)
    label = "action" if meta.get("labels", {}).get("kind") == "classes" else "angular"
    shards = _shards(root, meta)
    picks: list[tuple[int, int]] = []  # (shard, row)
    if ids:
        found: dict[str, tuple[int, int]] = {}
        for si, (_, path, _) in enumerate(shards):
            col = _read(path, ["instance_id"]).column("instance_id").to_pylist()
            pos = {v: i for i, v in enumerate(col)}
            for want in ids:
                if want in pos and want not in found:
                    found[want] = (si, pos[want])
        missing = [i for i in ids if i not in found]
        if missing:
            msg = (
                f"{root}: no instance {missing[0]!r} in the dataset (ids look like 'recording/end')"
            )
            raise UsageError(msg)
        picks = [found[i] for i in ids]
    else:
        k = 3 if random is None else random
        total = sum(r for _, _, r in shards)
        if not 1 <= k <= total:
            raise UsageError(f"--random {k}: the dataset holds {total} instances")
        chosen = np.sort(np.random.default_rng(seed).choice(total, size=k, replace=False))
        starts = np.cumsum([0] + [r for _, _, r in shards])
        for g in chosen.tolist():
            si = int(np.searchsorted(starts, g, side="right")) - 1
            picks.append((si, g - int(starts[si])))
    out_ids, splits, ranges, labels = [], [], [], []
    for si in sorted({s for s, _ in picks}):
        split, path, _ = shards[si]
        rows = [r for s, r in picks if s == si]
        table = _read(path, ["instance_id", "ranges", label]).take(pa.array(rows))
        length = meta["instance"]["length"]
        r = np.asarray(table.column("ranges").combine_chunks().flatten().flatten())
        ranges.append(r.reshape(len(rows), length, -1))
        lab = np.asarray(table.column(label).combine_chunks().flatten(), dtype=np.float32)
        labels.append(lab.reshape(len(rows), length))
        out_ids += [str(v) for v in table.column("instance_id").to_pylist()]
        splits += [split] * len(rows)
    order = {key: i for i, key in enumerate(ids or [])}
    idx = sorted(range(len(out_ids)), key=lambda i: order.get(out_ids[i], i))
    upper = float(Profile.from_dict(meta["profile"], origin=str(root)).upper_bounds.max())
    return InstanceRows(
        dataset=f"{meta['name']}@{meta['version']}",
        ids=[out_ids[i] for i in idx],
        splits=[splits[i] for i in idx],
        ranges=np.concatenate(ranges)[idx].astype(np.float32),
        labels=np.concatenate(labels)[idx],
        label=label,
        upper=upper,
    )


def _plot_2d(plt: Any, rows: InstanceRows) -> Any:
    k = len(rows.ids)
    length, n = rows.ranges.shape[1:]
    fig = plt.figure(figsize=(3.2 * k + 0.8, 5.2))
    grid = fig.add_gridspec(1, 2 * k + 1, width_ratios=[4, 1.4] * k + [0.25], wspace=0.35)
    image = None
    for i in range(k):
        ax = fig.add_subplot(grid[0, 2 * i])
        image = ax.imshow(
            rows.ranges[i],
            aspect="auto",
            cmap="viridis",
            vmin=0.0,
            vmax=rows.upper,
            interpolation="nearest",
            extent=(-0.5, n - 0.5, length - 0.5, -0.5),
        )
        ax.set_xlabel("sensor index")
        if i == 0:
            ax.set_ylabel("timestamp (0 = oldest)")
        ax.set_title(f"{rows.ids[i]}\n({rows.splits[i]})", fontsize=8)
        side = fig.add_subplot(grid[0, 2 * i + 1], sharey=ax)
        side.plot(rows.labels[i], np.arange(length), color="#d62728", lw=1.2)
        side.axvline(0.0, color="gray", lw=0.5)
        side.set_xlabel("angular (rad/s)" if rows.label == "angular" else "action", fontsize=8)
        side.tick_params(axis="y", labelleft=False)
        side.tick_params(axis="x", labelsize=7)
        if rows.label == "angular":
            lim = max(0.2, float(np.abs(rows.labels).max()) * 1.1)
            side.set_xlim(-lim, lim)
    cax = fig.add_subplot(grid[0, -1])
    fig.colorbar(image, cax=cax, label="distance (m)")
    fig.suptitle(f"{rows.dataset}: DST instances (2-D)", fontsize=10)
    return fig


def _plot_3d(plt: Any, rows: InstanceRows) -> Any:
    from matplotlib import colormaps
    from matplotlib.colors import Normalize

    k = len(rows.ids)
    length, n = rows.ranges.shape[1:]
    if length < SLICE * SLICES:
        msg = f"the 3-D view needs instances of at least {SLICE * SLICES} samples, not {length}"
        raise UsageError(msg)
    cmap = colormaps["viridis"]
    norm = Normalize(0.0, rows.upper)
    fig = plt.figure(figsize=(5.2 * k + 1.2, 4.6))
    fig.subplots_adjust(left=0.0, right=0.88, top=0.86, bottom=0.02, wspace=0.05)
    for i in range(k):
        ax = fig.add_subplot(1, k, i + 1, projection="3d")
        cube = rows.ranges[i][-SLICE * SLICES :].reshape(SLICES, SLICE, n)
        xs, zs = np.meshgrid(np.arange(n + 1) - 0.5, np.arange(SLICE + 1) - 0.5)
        for c in range(SLICES):
            ax.plot_surface(
                xs,
                np.full_like(xs, c * 4.0),
                zs,
                facecolors=cmap(norm(cube[c])),
                shade=False,
                rstride=1,
                cstride=1,
                linewidth=0.0,
                antialiased=False,
            )
        ax.set_xlabel("sensor index", fontsize=8)
        ax.set_ylabel("time index", fontsize=8)
        ax.set_zlabel("timestamp", fontsize=8)
        ax.set_yticks([0.0, 4.0, 8.0], labels=["0", "1", "2"])
        ax.set_zlim(SLICE - 0.5, -0.5)
        ax.view_init(elev=18, azim=-58)
        y = float(rows.labels[i][-1])
        what = f"angular {y:+.2f} rad/s" if rows.label == "angular" else f"action {y:.0f}"
        ax.set_title(f"{rows.ids[i]} ({rows.splits[i]})\nnewest {what}", fontsize=8)
    mappable = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(mappable, cax=fig.add_axes((0.91, 0.2, 0.015, 0.55)), label="distance (m)")
    fig.suptitle(f"{rows.dataset}: DST instances (3-D, three {SLICE}-sample slices)", fontsize=10)
    return fig


def plot_instances(rows: InstanceRows, path: Path, *, view: PlotView = PlotView.TWO_D) -> Path:
    """Draw the instances as Fig. 4 (2d) or Fig. 5 (3d) into a PNG at `path`."""
    plt = pyplot()
    fig = _plot_2d(plt, rows) if view is PlotView.TWO_D else _plot_3d(plt, rows)
    return save_png(fig, path, dpi=130)

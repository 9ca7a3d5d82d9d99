"""PNG figures for `studkit compare --plots DIR`, drawn with matplotlib's headless Agg backend.

`labels.png`: each dataset's label histograms (class shares, or linear and angular velocity);
`ranges.png`: each dataset's per-sensor range distribution (box q25-q75, whiskers q01-q99,
median line, mean dot); `autocorrelation.png`: the mean lag correlation of the ranges against
the lag in seconds, one curve per dataset. Everything is drawn from the computed facts.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from studkit.compare import SATURATION_FRACTION, DatasetFacts, Histogram, unique_titles
from studkit.plotting import pyplot, save_png

DPI = 110


def _histogram(ax: Any, hist: Histogram, title: str) -> None:
    counts = np.asarray(hist.counts, dtype=np.float64)
    share = counts / counts.sum() if counts.sum() else counts
    if hist.categories:
        x = np.arange(len(hist.categories))
        ax.bar(x, share, color="tab:blue")
        ax.set_xticks(x, hist.categories, rotation=20, ha="right", fontsize=8)
        ax.set_xlabel("class")
    elif counts.size:
        ax.stairs(share, np.asarray(hist.edges), fill=True, color="tab:blue", alpha=0.7)
        ax.set_xlabel(f"{hist.label} ({hist.unit})" if hist.unit else hist.label)
    ax.set_ylabel("share of samples")
    ax.set_title(title, fontsize=9)


def plot_labels(datasets: Sequence[DatasetFacts], path: Path) -> Path:
    plt = pyplot()
    cols = max(len(d.labels.histograms) for d in datasets)
    fig, axes = plt.subplots(
        len(datasets), cols, figsize=(4.2 * cols, 3.0 * len(datasets)), squeeze=False
    )
    for row, d, title in zip(axes, datasets, unique_titles(datasets), strict=True):
        for k, ax in enumerate(row):
            if k < len(d.labels.histograms):
                hist = d.labels.histograms[k]
                _histogram(ax, hist, f"{title}: {hist.label}")
            else:
                ax.axis("off")
    fig.suptitle("Label distribution over distinct samples")
    fig.tight_layout()
    return save_png(fig, path, dpi=DPI)


def plot_ranges(datasets: Sequence[DatasetFacts], path: Path) -> Path:
    plt = pyplot()
    width = max(6.0, 0.32 * max(d.n_sensors for d in datasets) + 2)
    fig, axes = plt.subplots(len(datasets), 1, figsize=(width, 3.0 * len(datasets)), squeeze=False)
    for ax, d, title in zip(axes[:, 0], datasets, unique_titles(datasets), strict=True):
        r = d.ranges
        stats = [
            {"label": r.names[i], "med": r.q50[i], "q1": r.q25[i], "q3": r.q75[i]}
            | {"whislo": r.q01[i], "whishi": r.q99[i], "mean": r.mean[i], "fliers": []}
            for i in range(len(r.names))
        ]
        ax.bxp(stats, showmeans=True, showfliers=False)
        ax.tick_params(axis="x", labelrotation=90, labelsize=7)
        ax.set_ylabel("range (m)")
        sat = f"{100 * d.saturated_fraction:.1f} %"
        ax.set_title(
            f"{title}: per-sensor ranges (box q25-q75, whiskers q01-q99); "
            f"saturated (>= {SATURATION_FRACTION:g} x bound) {sat}",
            fontsize=9,
        )
    fig.tight_layout()
    return save_png(fig, path, dpi=DPI)


def plot_autocorrelation(datasets: Sequence[DatasetFacts], path: Path) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.0))
    for d, title in zip(datasets, unique_titles(datasets), strict=True):
        lags = np.arange(1, len(d.autocorrelation) + 1) / d.rate_hz
        ax.plot(lags, np.asarray(d.autocorrelation, dtype=np.float64), marker=".", label=title)
    ax.set_xlabel("lag (s)")
    ax.set_ylabel("correlation of ranges (mean over sensors)")
    ax.set_title("Temporal autocorrelation of the ranges within segments", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_png(fig, path, dpi=DPI)


def write_plots(datasets: Sequence[DatasetFacts], folder: Path) -> list[Path]:
    """The three figures under `folder`, written atomically; their paths."""
    return [
        plot_labels(datasets, folder / "labels.png"),
        plot_ranges(datasets, folder / "ranges.png"),
        plot_autocorrelation(datasets, folder / "autocorrelation.png"),
    ]

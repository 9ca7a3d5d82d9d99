"""A map as a figure: walls, scene regions with their names, the route and a driven path.

With a simlog the path is drawn in blue, recovery ticks in orange, collisions as red crosses
and segment starts as green dots, so one picture shows where a run went and what went wrong.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studkit.plotting import pyplot, save_png
from studkit.sim.maps import SimMap
from studkit.sim.simlog import SimlogData

__all__ = ["plot_map"]


def _runs(mask: np.ndarray[tuple[int], np.dtype[np.bool_]]) -> list[tuple[int, int]]:
    """(start, stop) of each run of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def plot_map(sim_map: SimMap, path: Path, *, log: SimlogData | None = None) -> Path:
    """Draw the map (and the path of `log`) into a PNG at `path`."""
    plt = pyplot()
    from matplotlib.collections import LineCollection
    from matplotlib.patches import Rectangle

    x0, y0, x1, y1 = sim_map.bounds()
    span = max(x1 - x0, y1 - y0, 1.0)
    scale = 15.0 / span
    fig, ax = plt.subplots(
        figsize=(max(6.0, (x1 - x0) * scale + 1.5), max(5.0, (y1 - y0) * scale + 1.5))
    )
    for s in sim_map.scenes:
        ax.add_patch(
            Rectangle(
                (s.x_min, s.y_min),
                s.x_max - s.x_min,
                s.y_max - s.y_min,
                facecolor="#dde6ff",
                edgecolor="#7f96d9",
                linewidth=0.4,
                zorder=0,
            )
        )
        cx, cy = s.centre
        ax.text(cx, cy, s.name, fontsize=4.5, ha="center", va="center", color="#23408f", zorder=4)
    segs = list(sim_map.walls.reshape(-1, 2, 2))
    ax.add_collection(LineCollection(segs, colors="black", linewidths=0.8, zorder=2))
    if sim_map.route.shape[0] >= 2:
        r = np.vstack([sim_map.route, sim_map.route[:1]])
        ax.plot(r[:, 0], r[:, 1], color="#3a9a3a", lw=0.5, ls="--", zorder=1, label="route")
    if sim_map.home is not None:
        hx, hy, _ = sim_map.home
        ax.plot([hx], [hy], marker="*", color="#3a9a3a", ms=9, zorder=5, label="home")
    title = f"{sim_map.name}: {sim_map.n_walls} walls, {len(sim_map.scenes)} scenes"
    if log is not None and log.pose is not None:
        xy = log.pose[:, :2]
        for seg in np.unique(log.segment).tolist():
            idx = np.flatnonzero(log.segment == seg)
            ax.plot(xy[idx, 0], xy[idx, 1], color="#1f5fbf", lw=0.7, zorder=3)
            ax.plot([xy[idx[0], 0]], [xy[idx[0], 1]], "o", color="#2ca02c", ms=3, zorder=5)
        for a, b in _runs(log.recovery):
            ax.plot(xy[a:b, 0], xy[a:b, 1], color="#ff7f0e", lw=1.2, zorder=4)
        hit = np.flatnonzero(log.collision)
        ax.plot(xy[hit, 0], xy[hit, 1], "x", color="#d62728", ms=7, mew=1.5, zorder=6)
        ax.plot([], [], color="#1f5fbf", lw=0.7, label="driven path")
        ax.plot([], [], color="#ff7f0e", lw=1.2, label="recovery")
        ax.plot([], [], "x", color="#d62728", label="collision")
        minutes = (len(log) / float(log.header["rate_hz"])) / 60.0
        title += (
            f"; {len(log)} ticks ({minutes:.1f} min), {int(log.collision.sum())} collisions, "
            f"{100 * log.recovery.mean():.1f} % recovery"
        )
    elif log is not None:
        title += " (the log has no poses to draw)"
    pad = 0.03 * span
    ax.set_xlim(x0 - pad, x1 + pad)
    ax.set_ylim(y0 - pad, y1 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right", fontsize=6, framealpha=0.85)
    ax.grid(True, lw=0.2)
    fig.tight_layout()
    return save_png(fig, path, dpi=200)

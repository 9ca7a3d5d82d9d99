"""The benchmark's figures: Fig. 7 (Algorithm 1 per length) and Fig. 9 (test predictions)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from studkit.bench.select import LengthResult
from studkit.plotting import pyplot, save_png

__all__ = ["plot_fig7", "plot_fig9"]


def plot_fig7(results: Sequence[LengthResult], best: int, path: Path) -> Path:
    """RMSE (a), R² and R²_M (b) and the chosen hidden size (c) against L; L* starred."""
    plt = pyplot()
    lengths = [r.length for r in results]
    rmse = [r.score.rmse for r in results]
    r2 = [r.score.r2 for r in results]
    r2m = [r.score.r2_m for r in results]
    hidden = [r.hidden for r in results]
    k = lengths.index(best)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
    axes[0].plot(lengths, rmse, marker=".")
    axes[0].plot([best], [rmse[k]], marker="*", ms=14, color="tab:red")
    axes[0].set_title("(a) RMSE")
    axes[1].plot(lengths, r2, marker=".", label="R²")
    axes[1].plot(lengths, r2m, marker=".", label="R²_M")
    axes[1].plot([best], [r2m[k]], marker="*", ms=14, color="tab:red", label=f"L* = {best}")
    axes[1].set_title("(b) R² and R²_M")
    axes[1].legend(fontsize=8)
    axes[2].bar(lengths, hidden, color="tab:gray")
    axes[2].set_title("(c) hidden neurons")
    for ax in axes:
        ax.set_xlabel("sequence length L")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_png(fig, path)


def plot_fig9(
    truth: npt.ArrayLike, predictions: Mapping[str, npt.ArrayLike], path: Path, rate_hz: float
) -> Path:
    """Predicted angular velocity of each model against the human command on test data."""
    plt = pyplot()
    y = np.asarray(truth, dtype=np.float64)
    t = np.arange(y.size) / rate_hz
    fig, axes = plt.subplots(
        len(predictions), 1, figsize=(11, 2.6 * len(predictions)), squeeze=False
    )
    for ax, (name, pred) in zip(axes[:, 0], predictions.items(), strict=True):
        ax.plot(t, y, color="black", lw=1.2, label="human command")
        ax.plot(t, np.asarray(pred, dtype=np.float64), color="tab:orange", lw=1.0, label=name)
        ax.set_ylabel("angular (rad/s)")
        ax.legend(fontsize=8, loc="upper right")
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time along the test stretch (s)")
    fig.tight_layout()
    return save_png(fig, path)

"""matplotlib, imported on demand with the headless Agg backend, and atomic PNG saving."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from studkit.atomic import staged
from studkit.errors import MissingDependencyError

MATPLOTLIB_HINT = "pip install matplotlib (a dependency of studkit)"


def pyplot() -> Any:
    """`matplotlib.pyplot` on the Agg backend (no display needed)."""
    try:
        import matplotlib

        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt
    except ImportError as err:
        msg = f"plotting needs matplotlib, which is not installed: {MATPLOTLIB_HINT}"
        raise MissingDependencyError(msg) from err
    return plt


def save_png(fig: Any, path: Path, *, dpi: int = 120) -> Path:
    """Save the figure as a PNG at `path` (atomically), then close it."""
    plt = pyplot()
    try:
        with staged(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    finally:
        plt.close(fig)
    return path

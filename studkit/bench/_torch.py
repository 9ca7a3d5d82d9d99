"""Lazy, checked import of PyTorch and the deterministic set-up every run uses."""

from __future__ import annotations

import importlib
from functools import cache
from typing import Any

from studkit.errors import MissingDependencyError

__all__ = ["TORCH_HINT", "require_torch", "seed_everything"]

TORCH_HINT = "install studkit's 'bench' extra: pip install 'studkit[bench]' (torch==2.13.0)"


@cache
def require_torch() -> Any:
    """The torch module, or MissingDependencyError naming the extra to install."""
    try:
        return importlib.import_module("torch")
    except ImportError as err:
        msg = f"the benchmark needs PyTorch, which is not installed; {TORCH_HINT}"
        raise MissingDependencyError(msg) from err


def seed_everything(seed: int, threads: int | None = None) -> Any:
    """Seed torch, make it deterministic and fix its thread count; returns torch."""
    torch = require_torch()
    torch.manual_seed(seed)
    torch.use_deterministic_algorithms(True)
    if threads is not None:
        torch.set_num_threads(threads)
    return torch

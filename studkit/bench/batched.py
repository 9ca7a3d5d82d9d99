"""An MLP per fold in one module: k independent MLPs trained with one batched matmul.

Weights are stacked over a leading fold axis and applied with `torch.bmm`, so one step trains
every fold; Adam is element-wise and the loss a sum of per-fold losses, so each fold's
weights follow the updates they would get alone. Folds that have stopped early drop out of the
forward pass (`forward(x, folds=...)`), so the batched model does no more work than k models.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

from studkit.bench._torch import require_torch

__all__ = ["fold_mlp"]


@cache
def _fold_mlp_class() -> type:
    torch = require_torch()
    nn = torch.nn
    base: Any = nn.Module

    class FoldMLP(base):  # type: ignore[misc]
        """`folds` MLPs Linear(d, h) -> ReLU -> Dropout -> Linear(h, 1) on (F, B, d) inputs."""

        def __init__(self, folds: int, inputs: int, hidden: int, dropout: float) -> None:
            super().__init__()
            # nn.Linear's default initialisation: U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
            a, b = 1.0 / math.sqrt(inputs), 1.0 / math.sqrt(hidden)
            self.w1 = nn.Parameter(torch.empty(folds, inputs, hidden).uniform_(-a, a))
            self.b1 = nn.Parameter(torch.empty(folds, 1, hidden).uniform_(-a, a))
            self.w2 = nn.Parameter(torch.empty(folds, hidden, 1).uniform_(-b, b))
            self.b2 = nn.Parameter(torch.empty(folds, 1, 1).uniform_(-b, b))
            self.p = float(dropout)

        def drop(self, h: Any) -> Any:
            """Inverted dropout from a uniform mask (3x faster on CPU than nn.Dropout's)."""
            if not self.training or self.p == 0.0:
                return h
            keep = torch.rand(h.shape, dtype=h.dtype) >= self.p
            return h * keep * (1.0 / (1.0 - self.p))

        def forward(self, x: Any, folds: Any = None) -> Any:
            """(F', B) predictions for (F', B, d) inputs of the folds `folds` (default all)."""
            w1, b1, w2, b2 = self.w1, self.b1, self.w2, self.b2
            if folds is not None:
                w1, b1, w2, b2 = w1[folds], b1[folds], w2[folds], b2[folds]
            h = self.drop(torch.relu(torch.baddbmm(b1, x, w1)))
            return torch.baddbmm(b2, h, w2).squeeze(-1)

        def forward_fold(self, fold: int, x: Any) -> Any:
            """Predictions of one fold's MLP for (B, d) inputs."""
            h = self.drop(torch.relu(torch.addmm(self.b1[fold], x, self.w1[fold])))
            return torch.addmm(self.b2[fold], h, self.w2[fold]).squeeze(-1)

    return FoldMLP


def fold_mlp(folds: int, inputs: int, hidden: int, dropout: float = 0.5) -> Any:
    """A FoldMLP module (torch imported on first use)."""
    return _fold_mlp_class()(folds, inputs, hidden, dropout)

"""The paper's benchmark models and a registry that also takes a user's `module:factory`.

- `constant`: always predicts 0 (the weak baseline of Table I);
- `mlp`: one hidden ReLU layer, dropout 0.5, one output (Section IV-C);
- `mpilotnet`: Section IV-D / Fig. 8 — (x - 2.5) / 5, conv 24/36/48 5x5 stride 2, conv 64/64 3x3,
  no pooling, flatten, dropout 0.5, FC 512, dropout 0.5, one output. ReLU follows every conv and
  the FC layer (the paper does not name the activation; PilotNet's convs are followed by one).

A factory takes the input shape of one x (without the batch axis) and keyword options and
returns a `torch.nn.Module` mapping `(B, *shape)` to `(B,)` or `(B, 1)` predictions.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any

from studkit.bench._torch import require_torch
from studkit.errors import UsageError

__all__ = [
    "MODELS",
    "ModelEntry",
    "build_model",
    "count_parameters",
    "resolve_model",
]

Factory = Callable[..., Any]

MLP_HIDDEN = 320
"""Hidden size of Table I's MLP: 192 inputs x 320 + 320 + 320 + 1 = 62,081 ≈ the paper's 6.21e4."""


@cache
def _classes() -> dict[str, type]:
    """The nn.Module classes, built on first use so this module imports without torch."""
    torch = require_torch()
    base: Any = torch.nn.Module

    class Constant(base):  # type: ignore[misc]
        """Predicts `value` for every input; no parameters."""

        def __init__(self, value: float = 0.0) -> None:
            super().__init__()
            self.value = float(value)

        def forward(self, x: Any) -> Any:
            return torch.full((x.shape[0],), self.value, dtype=x.dtype, device=x.device)

    class PaperNormalize(base):  # type: ignore[misc]
        """(x - 2.5) / 5: ranges of 0..5 m to [-0.5, 0.5]."""

        def forward(self, x: Any) -> Any:
            return (x - 2.5) / 5.0

    return {"Constant": Constant, "PaperNormalize": PaperNormalize}


def constant(input_shape: tuple[int, ...], *, value: float = 0.0) -> Any:
    """The constant estimator (0 by default)."""
    del input_shape
    return _classes()["Constant"](value)


def mlp(input_shape: tuple[int, ...], *, hidden: int = MLP_HIDDEN, dropout: float = 0.5) -> Any:
    """Linear(d, hidden) -> ReLU -> Dropout -> Linear(hidden, 1) over flat inputs of size d."""
    nn = require_torch().nn
    if len(input_shape) != 1:
        msg = f"the MLP takes flat (1d view) inputs, got shape {input_shape}; use --view 1d"
        raise UsageError(msg)
    return nn.Sequential(
        nn.Linear(input_shape[0], hidden),
        nn.ReLU(),
        nn.Dropout(dropout),
        nn.Linear(hidden, 1),
    )


def mpilotnet(input_shape: tuple[int, ...], *, dropout: float = 0.5) -> Any:
    """MPilotNet of Fig. 8 for inputs `(channels, 66, 200)` of raw ranges in metres."""
    torch = require_torch()
    nn = torch.nn
    if len(input_shape) != 3:
        msg = f"MPilotNet takes images (channels, H, W) (2d / 3d view), got shape {input_shape}"
        raise UsageError(msg)
    channels = input_shape[0]
    layers: list[Any] = [_classes()["PaperNormalize"]()]
    for c_in, c_out, k, s in (
        (channels, 24, 5, 2),
        (24, 36, 5, 2),
        (36, 48, 5, 2),
        (48, 64, 3, 1),
        (64, 64, 3, 1),
    ):
        layers += [nn.Conv2d(c_in, c_out, k, stride=s), nn.ReLU()]
    features = nn.Sequential(*layers)
    with torch.no_grad():
        flat = int(math.prod(features(torch.zeros(1, *input_shape)).shape[1:]))
    return nn.Sequential(
        features,
        nn.Flatten(),
        nn.Dropout(dropout),
        nn.Linear(flat, 512),
        nn.ReLU(),
        nn.Dropout(dropout),
        nn.Linear(512, 1),
    )


@dataclass(frozen=True)
class ModelEntry:
    """A model: its factory, the view and L it is trained on by default, its Adam rate."""

    name: str
    factory: Factory
    view: str
    length: int
    lr: float
    trainable: bool = True
    normalize: str | None = None
    """How the loader scales the ranges (`paper` = (x - 2.5) / 5); None: the model does."""


MODELS: dict[str, ModelEntry] = {
    "constant": ModelEntry("constant", constant, "1d", 12, 0.0, trainable=False),
    "mlp": ModelEntry("mlp", mlp, "1d", 12, 1e-3, normalize="paper"),
    "mpilotnet": ModelEntry("mpilotnet", mpilotnet, "2d", 12, 1e-4),
    "mpilotnet3d": ModelEntry("mpilotnet3d", mpilotnet, "3d", 12, 1e-4),
}


def resolve_model(name: str, *, view: str = "2d", length: int = 12, lr: float = 1e-3) -> ModelEntry:
    """A registered model by name, or a user's `package.module:factory` (given view, L, lr)."""
    if name in MODELS:
        return MODELS[name]
    module_name, sep, attr = name.partition(":")
    if not sep or not module_name or not attr:
        msg = (
            f"unknown model {name!r}; choose one of {', '.join(MODELS)} "
            "or give your own as package.module:factory"
        )
        raise UsageError(msg)
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        msg = f"cannot import the model module {module_name!r}: {err}"
        raise UsageError(msg) from err
    factory = getattr(module, attr, None)
    if not callable(factory):
        msg = f"{module_name!r} has no callable {attr!r} (a factory: input_shape -> nn.Module)"
        raise UsageError(msg)
    return ModelEntry(name, factory, view, length, lr)


def build_model(entry: ModelEntry, input_shape: tuple[int, ...], **options: Any) -> Any:
    """The model of `entry` for inputs of `input_shape`, checked to be a torch.nn.Module."""
    torch = require_torch()
    model = entry.factory(tuple(input_shape), **options)
    if not isinstance(model, torch.nn.Module):
        msg = f"model factory {entry.name!r} returned {type(model).__name__}, not a torch.nn.Module"
        raise UsageError(msg)
    return model


def count_parameters(model: Any) -> int:
    """Trainable parameters of a torch module."""
    return int(sum(p.numel() for p in model.parameters() if p.requires_grad))

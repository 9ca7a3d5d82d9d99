"""What y is for `studkit.load(..., target=...)`: the :class:`Target` enum and its choice.

A dataset is labelled with continuous velocities (`linear`, `angular`) or with class indices
(`action`); :func:`choose_target` turns the `target` argument (None: the dataset's natural one)
into a :class:`Target` and refuses one whose label columns dataset.json does not describe.
"""

from __future__ import annotations

import enum
from typing import Any

from studkit.errors import UsageError
from studkit.format.schema import LABEL_COLUMN_CLASSES, LABEL_COLUMNS_CONTINUOUS

__all__ = ["Target", "choose_target"]


class Target(enum.StrEnum):
    """What y is: the newest sample's angular or linear velocity, both, or its class index."""

    ANGULAR = "angular"
    LINEAR = "linear"
    BOTH = "both"
    CLASS = "class"

    @property
    def columns(self) -> tuple[str, ...]:
        if self is Target.BOTH:
            return LABEL_COLUMNS_CONTINUOUS  # (linear, angular)
        if self is Target.CLASS:
            return (LABEL_COLUMN_CLASSES,)
        return (self.value,)


def choose_target(target: Target | str | None, meta: dict[str, Any], where: str) -> Target:
    """`target` as a Target (None: class index for class-labelled data, else angular velocity),
    refused unless dataset.json's fields hold its label columns."""
    kind = meta.get("labels", {}).get("kind", "continuous")
    fields = meta.get("fields", {})
    if target is None:
        chosen = Target.CLASS if kind == "classes" else Target.ANGULAR
    else:
        try:
            chosen = Target(target)
        except ValueError:
            choices = ", ".join(repr(t.value) for t in Target)
            msg = f"unknown target {target!r}; choose one of {choices}"
            raise UsageError(msg) from None
    missing = [c for c in chosen.columns if c not in fields]
    if missing:
        have = [t.value for t in Target if all(c in fields for c in t.columns)]
        msg = (
            f"dataset {where} has no {'/'.join(missing)} labels for target {chosen.value!r} "
            f"(its labels are {kind}); targets it offers: {', '.join(have) or 'none'}"
        )
        raise UsageError(msg)
    return chosen

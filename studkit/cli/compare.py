"""`studkit compare DATASET... [--format table|markdown|json] [--plots DIR]`: side by side."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from pathlib import Path

import click

from studkit.compare import SATURATION_FRACTION, DatasetFacts, compare_datasets, unique_titles
from studkit.constants import SPLITS

Row = tuple[str, list[str]]


def _pct(x: float) -> str:
    return "n/a" if not math.isfinite(x) else f"{100 * x:.2f} %"


def _f(x: float, digits: int = 3) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.{digits}f}"


def _duration(s: float) -> str:
    return f"{s:.1f} s" if s < 120 else f"{s:.1f} s ({s / 60:.1f} min)"


def _label_lines(d: DatasetFacts) -> list[str]:
    lab = d.labels
    if lab.kind == "classes":
        (hist,) = lab.histograms
        total = sum(hist.counts) or 1
        return [
            f"{name} {n} ({100 * n / total:.1f} %)"
            for name, n in zip(hist.categories, hist.counts, strict=True)
        ]
    return [
        f"{s.label} mean {_f(s.mean)} sd {_f(s.std)} [q01 {_f(s.q01)}, q99 {_f(s.q99)}]"
        + (f" {s.unit}" if s.unit else "")
        for s in lab.summaries
    ]


def _sensor(d: DatasetFacts, i: int) -> str:
    r = d.ranges
    if i >= len(r.names):
        return ""
    spread = f"[{_f(r.minimum[i], 2)}, {_f(r.maximum[i], 2)}]"
    return f"{r.names[i]} {_f(r.mean[i], 2)} ± {_f(r.std[i], 2)} {spread}"


def _multi(
    label: str, datasets: Sequence[DatasetFacts], lines: Callable[[DatasetFacts], list[str]]
) -> list[Row]:
    cells = [lines(d) for d in datasets]
    depth = max((len(c) for c in cells), default=0)
    return [
        (label if k == 0 else "", [c[k] if k < len(c) else "" for c in cells]) for k in range(depth)
    ]


def _changes(d: DatasetFacts) -> str:
    lab = d.labels
    return f"{_pct(lab.change_fraction)} ({lab.changes} of {lab.pairs})"


def _extent(d: DatasetFacts) -> str:
    lo = min(d.ranges.minimum, default=math.nan)
    hi = max(d.ranges.maximum, default=math.nan)
    return f"{_f(lo)} / {_f(hi)}"


def _leak(d: DatasetFacts) -> str:
    k = d.leakage
    return f"{k.sharing} of {k.test_instances} ({_pct(k.fraction)})"


HEAD: tuple[tuple[str, Callable[[DatasetFacts], str]], ...] = (
    ("path", lambda d: d.path),
    ("profile", lambda d: d.profile),
    ("sensors", lambda d: str(d.n_sensors)),
    ("rate", lambda d: f"{d.rate_hz:g} Hz"),
    ("recordings", lambda d: str(d.recordings)),
    ("duration", lambda d: _duration(d.duration_s)),
    ("samples (distinct)", lambda d: str(d.samples)),
)
LABELS: tuple[tuple[str, Callable[[DatasetFacts], str]], ...] = (
    ("split method", lambda d: d.split_method),
    ("label kind", lambda d: d.labels.kind),
)
TAIL: tuple[tuple[str, Callable[[DatasetFacts], str]], ...] = (
    ("label changes between neighbours", _changes),
    (
        f"saturated readings (>= {SATURATION_FRACTION:g} x bound)",
        lambda d: _pct(d.saturated_fraction),
    ),
    ("range min / max (m)", _extent),
    ("neighbour correlation (lag 1)", lambda d: _f(d.neighbour_correlation)),
    ("test instances sharing samples with train", _leak),
)


def rows(datasets: Sequence[DatasetFacts]) -> list[Row]:
    """(row label, one cell per dataset) in display order."""

    def fields(spec: Sequence[tuple[str, Callable[[DatasetFacts], str]]]) -> list[Row]:
        return [(label, [fn(d) for d in datasets]) for label, fn in spec]

    splits = [(f"instances {s}", [str(d.instances[s]) for d in datasets]) for s in SPLITS]
    sensors = [
        (f"sensor {i}: mean ± sd [min, max] m", [_sensor(d, i) for d in datasets])
        for i in range(max(d.n_sensors for d in datasets))
    ]
    return [
        *fields(HEAD),
        *splits,
        *fields(LABELS),
        *_multi("label distribution", datasets, _label_lines),
        *fields(TAIL),
        *sensors,
    ]


def format_table(datasets: Sequence[DatasetFacts]) -> str:
    body = [("dataset", unique_titles(datasets)), *rows(datasets)]
    widths = [max(len(r[0]) for r in body)]
    widths += [max(len(r[1][k]) for r in body) for k in range(len(datasets))]
    lines = []
    for i, (label, cells) in enumerate(body):
        parts = [
            label.ljust(widths[0]),
            *(c.ljust(w) for c, w in zip(cells, widths[1:], strict=True)),
        ]
        lines.append("  ".join(parts).rstrip())
        if i == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def format_markdown(datasets: Sequence[DatasetFacts]) -> str:
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    head = ["", *unique_titles(datasets)]
    lines = [
        "| " + " | ".join(cell(h) for h in head) + " |",
        "|" + "---|" * len(head),
    ]
    lines += [
        "| " + " | ".join(cell(c) for c in [label, *cells]) + " |"
        for label, cells in rows(datasets)
    ]
    return "\n".join(lines)


def format_json(datasets: Sequence[DatasetFacts]) -> str:
    return json.dumps({"datasets": [d.to_dict() for d in datasets]}, indent=2, allow_nan=False)


FORMATS: dict[str, Callable[[Sequence[DatasetFacts]], str]] = {
    "table": format_table,
    "markdown": format_markdown,
    "json": format_json,
}


@click.command("compare")
@click.argument("datasets", nargs=-1, required=True)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(list(FORMATS)),
    default="table",
    show_default=True,
)
@click.option(
    "--plots",
    type=click.Path(path_type=Path, file_okay=False),
    default=None,
    help="Folder for labels.png, ranges.png and autocorrelation.png.",
)
def command(datasets: tuple[str, ...], fmt: str, plots: Path | None) -> None:
    """Compare datasets (folders or names) side by side, one column per dataset."""
    found = compare_datasets(list(datasets))
    if plots is not None:
        from studkit.compare_plots import write_plots
        from studkit.plotting import pyplot

        pyplot()
        for path in write_plots(found, plots):
            click.echo(f"wrote {path}", err=True)
    click.echo(FORMATS[fmt](found))

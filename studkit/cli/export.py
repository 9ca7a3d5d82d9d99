"""`studkit export DATASET --format stud-csv [--length L] -o FILE.csv`: back to legacy CSV."""

from __future__ import annotations

from pathlib import Path

import click

from studkit.export import ExportFormat, export_stud_csv


@click.command("export")
@click.argument("dataset")
@click.option(
    "--format",
    "fmt",
    type=click.Choice([f.value for f in ExportFormat]),
    default=ExportFormat.STUD_CSV.value,
    show_default=True,
    help="Output layout: the paper's CSV (one instance per row, 16 ranges, linear, angular).",
)
@click.option(
    "--length",
    type=int,
    default=None,
    help="Samples per row, the newest of each instance (default: the instance length).",
)
@click.option("-o", "--output", type=click.Path(path_type=Path), required=True)
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
def command(dataset: str, fmt: str, length: int | None, output: Path, overwrite: bool) -> None:
    """Write a dataset's instances (all splits, by recording and end) as a legacy STUD CSV."""
    ExportFormat(fmt)
    result = export_stud_csv(dataset, output, length=length, overwrite=overwrite)
    click.echo(
        f"wrote {result.path}: {result.rows} rows of {result.length} samples "
        f"({result.columns} columns)"
    )
    if result.dropped:
        click.echo(
            f"note: the conversion dropped {result.dropped} instances for leakage (block split); "
            "they are not in the dataset, so not in the export",
            err=True,
        )

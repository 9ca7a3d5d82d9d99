"""`studkit diff OLD NEW`: instances and fields that changed between two versions, and the bump."""

from __future__ import annotations

import json

import click

from studkit.diff import diff_datasets
from studkit.loader import resolve_dataset


@click.command("diff")
@click.argument("old")
@click.argument("new")
@click.option("--json", "as_json", is_flag=True, help="Print the whole difference as JSON.")
@click.option("--show", type=int, default=5, show_default=True, help="Instance ids shown per list.")
def command(old: str, new: str, as_json: bool, show: int) -> None:
    """Compare dataset OLD with NEW (folders or names like stud==1.0.0) instance by instance."""
    diff = diff_datasets(resolve_dataset(old), resolve_dataset(new))
    if as_json:
        click.echo(json.dumps(diff.to_dict(), indent=2))
    else:
        for line in diff.lines(limit=show):
            click.echo(line)

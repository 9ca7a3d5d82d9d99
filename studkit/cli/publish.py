"""`studkit publish DIR --repo-id NS/NAME`: upload a validated dataset version to the Hub."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from studkit.hub.publish import plan_publish, publish
from studkit.loader import resolve_dataset


@click.command("publish")
@click.argument("dataset")
@click.option("--repo-id", required=True, help="Hub dataset repository, NAMESPACE/NAME.")
@click.option("--private", is_flag=True, help="Create the repository private (if it is new).")
@click.option("--revision", default="main", show_default=True, help="Branch to commit to.")
@click.option("--create-pr", is_flag=True, help="Open a pull request instead of committing.")
@click.option("--dry-run", is_flag=True, help="Print the plan (files, bytes, tag); touch nothing.")
@click.option("--endpoint", default=None, help="Hub URL (default: $HF_ENDPOINT or huggingface.co).")
def command(
    dataset: str,
    repo_id: str,
    private: bool,
    revision: str,
    create_pr: bool,
    dry_run: bool,
    endpoint: str | None,
) -> None:
    """Validate DATASET, upload it in one commit, verify every remote file, tag it v{version}.

    The token comes from HF_TOKEN or `hf auth login` and is never printed.
    """
    root = Path(resolve_dataset(dataset))
    plan = plan_publish(
        root, repo_id, revision=revision, private=private, create_pr=create_pr, endpoint=endpoint
    )
    if dry_run:
        for line in plan.lines():
            click.echo(line)
        click.echo("dry run: nothing was uploaded")
        return
    result = publish(plan, progress=sys.stderr.isatty())
    where = f"{plan.endpoint}/datasets/{plan.repo_id}"
    if result.pr_url:
        click.echo(f"opened {result.pr_url} with {len(plan.files)} files (verified; not tagged)")
    else:
        click.echo(
            f"published {plan.name} {plan.version} to {where} as {plan.tag} "
            f"(commit {result.commit[:12]}, {len(plan.files)} files verified)"
        )

"""The `studkit` command: a click group and one thin module per command.

Every studkit error becomes one line on stderr and its exit code (2 for unusable input);
set `STUDKIT_DEBUG=1` to see the traceback instead.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import click

from studkit._version import __version__
from studkit.errors import StudkitError


class StudkitGroup(click.Group):
    """A group that maps studkit errors to one line and an exit code."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except StudkitError as err:
            if os.environ.get("STUDKIT_DEBUG"):
                raise
            click.echo(f"studkit: error: {err}", err=True)
            ctx.exit(err.exit_code)
        except KeyboardInterrupt:
            click.echo("studkit: interrupted; nothing was written", err=True)
            ctx.exit(130)


@click.group(cls=StudkitGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="studkit")
def cli() -> None:
    """Ultrasonic robot recordings in, versioned STUD datasets out."""


def _register() -> None:
    from studkit.cli import (
        bench,
        compare,
        convert,
        diff,
        export,
        info,
        inspect,
        plot,
        publish,
        simulate,
        validate,
    )

    modules = (convert, validate, inspect, info, export, compare, simulate, plot, diff, publish)
    for module in modules:
        cli.add_command(module.command)
    cli.add_command(plot.map_command)
    cli.add_command(bench.command)


_register()


def main() -> None:
    """Console-script entry point."""
    sys.exit(cli.main(prog_name="studkit"))


__all__ = ["cli", "main"]

"""`python -m studkit.cli ...`: the `studkit` command."""

from studkit.cli import main

main()

"""Well-known dataset names and the Hub repositories they are published under.

`studkit.load("stud")` looks here when no version of the name is under `$STUDKIT_HOME`: the
dataset is then fetched from its repository (tag `v{version}` for `name==VERSION`, else the
repository's main branch) through the Hugging Face cache.
"""

from __future__ import annotations

CATALOGUE: dict[str, str] = {
    "stud": "studkit/stud",
    "uci-wall-following": "studkit/uci-wall-following",
}


def repo_for(name: str) -> str | None:
    """The Hub repository id of a well-known dataset name, or None."""
    return CATALOGUE.get(name)

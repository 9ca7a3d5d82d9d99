"""Where a dataset is: a folder, a name under `$STUDKIT_HOME/datasets`, a Hub id or a URL.

:func:`resolve_source` gives the local folder (a Path, read memory-mapped) or, for a dataset
behind an fsspec URL (`s3://bucket/stud/1.0.0`, `hf://datasets/NS/NAME@v1.0.0`), its
:class:`~studkit.store.Location`, read in place. :func:`resolve_dataset` is the same for the
commands that need a local folder (a Path), and refuses a remote URL in one line.

- A bare name takes its newest version by semantic-version order; `name@1.2.0`, `name/1.2.0`
  or `name==1.2.0` picks one, `name==1.*` the newest 1.x. An existing folder always wins over a
  name. A catalogued name (`stud`) that is not local is fetched from the Hub.
- `hf://NS/NAME[@REV]` is downloaded into the Hugging Face cache and every file checked against
  checksums.sha256 before use (:mod:`studkit.hub.download`).
- `hf://datasets/NS/NAME[@REV]` and every other URL are read in place through fsspec; a URL
  folder without dataset.json is no dataset. `file://` URLs are local folders.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

from studkit.constants import studkit_home
from studkit.errors import DatasetNotFoundError, UsageError
from studkit.format.layout import DATASET_JSON
from studkit.store import Location, is_url, locate

__all__ = ["HUB_DATASETS_PREFIX", "HUB_PREFIX", "Source", "resolve_dataset", "resolve_source"]

Source = str | os.PathLike[str] | Location
"""What `studkit.load`, `validate` and `info` take: a path, a name, a Hub id, a URL, a Location."""

HUB_PREFIX = "hf://"
HUB_DATASETS_PREFIX = "hf://datasets/"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
_VERSION_GLOB = re.compile(r"^(0|[1-9]\d*)\.(?:(0|[1-9]\d*)\.)?\*$")
_SEMVER = re.compile(r"^(0|[1-9]\d*)\.(0|[1-9]\d*)\.(0|[1-9]\d*)(?:-([0-9A-Za-z.-]+))?$")


def _semver_key(text: str) -> tuple[Any, ...] | None:
    """Sort key in semantic-version precedence (1.10.0 > 1.9.0 > 1.9.0-rc.1), None if not semver."""
    m = _SEMVER.match(text)
    if m is None:
        return None
    core = (int(m[1]), int(m[2]), int(m[3]))
    if m[4] is None:
        return (*core, 1, ())
    parts = tuple((0, int(p), "") if p.isdigit() else (1, 0, p) for p in m[4].split("."))
    return (*core, 0, parts)


def _versions(folder: Path) -> list[str]:
    """Versions of a named dataset, oldest first; dot folders and non-semver names skipped."""
    found = []
    for child in folder.iterdir():
        key = _semver_key(child.name)
        if child.is_dir() and not child.name.startswith(".") and key is not None:
            found.append((key, child.name))
    return [name for _, name in sorted(found)]


def _parse_name(text: str) -> tuple[str, str | None] | None:
    """`name`, `name@1.2.0`, `name/1.2.0`, `name==1.2.0` or `name==1.*` as (name, version
    or pattern); None if it is no such thing."""
    if "==" in text:
        name, _, pattern = text.partition("==")
        known = _semver_key(pattern) is not None or _VERSION_GLOB.match(pattern)
        return (name, pattern) if _NAME.match(name) and known else None
    for sep in ("@", "/"):
        if sep in text:
            name, _, version = text.partition(sep)
            if _NAME.match(name) and _semver_key(version) is not None:
                return name, version
            return None
    return (text, None) if _NAME.match(text) else None


def _pick(versions: list[str], wanted: str) -> str | None:
    """`wanted` itself, or the newest of `versions` matching a pattern like 1.* or 1.2.*."""
    if not wanted.endswith("*"):
        return wanted if wanted in versions else None
    prefix = wanted[:-1]
    matching = [v for v in versions if v.startswith(prefix) and "-" not in v]
    return matching[-1] if matching else None


def _remote(name: str, version: str | None, home: Path, path: Path) -> Path:
    """A catalogued name that is not local: fetched from its Hub repository, or a clear error."""
    from studkit.hub.catalogue import repo_for

    repo_id = repo_for(name)
    hint = "convert one, set STUDKIT_HOME or pass a dataset folder"
    if repo_id is None or (version is not None and version.endswith("*")):
        msg = f"no dataset {name!r} under {home} (and no folder {path}); {hint}"
        raise DatasetNotFoundError(msg)
    from studkit.errors import HubError
    from studkit.hub.download import fetch

    try:
        return fetch(repo_id, f"v{version}" if version else None)
    except HubError as err:
        msg = (
            f"no dataset {name!r} under {home}, and fetching hf://{repo_id} failed ({err}); "
            f"{hint}, or set HF_ENDPOINT to a reachable Hub"
        )
        raise DatasetNotFoundError(msg) from err


def _hub(text: str, revision: str | None) -> Path:
    """`hf://NS/NAME` or `hf://NS/NAME@REV`, downloaded and verified."""
    from studkit.hub.download import fetch

    repo, _, rev = text.removeprefix(HUB_PREFIX).partition("@")
    return fetch(repo, rev or revision)


def _hub_url(url: str, revision: str | None) -> str:
    """`hf://datasets/NS/NAME` with `revision` as `@REV` (HfFileSystem's spelling)."""
    if revision is None:
        return url
    head = url.removeprefix(HUB_DATASETS_PREFIX).split("/")
    repo = "/".join(head[:2])
    if "@" in repo:
        given = repo.partition("@")[2]
        if given != revision:
            msg = f"{url}: revision {given!r} in the URL and revision={revision!r} differ; give one"
            raise UsageError(msg)
        return url
    return HUB_DATASETS_PREFIX + "/".join([f"{repo}@{revision}", *head[2:]])


def _folder(path: Path) -> Path:
    """A local dataset folder, or a clear error."""
    if not path.is_dir():
        msg = f"no dataset folder {path}"
        raise DatasetNotFoundError(msg)
    if not (path / DATASET_JSON).is_file():
        msg = f"no studkit dataset in {path}: it has no {DATASET_JSON}"
        raise DatasetNotFoundError(msg)
    return path


def _at(where: Location) -> Path | Location:
    """A dataset folder behind a Location: its local path, or the Location once dataset.json
    is seen there. A folder without dataset.json is no dataset, whatever else it holds."""
    local = where.local_path
    if local is not None:
        return _folder(local)
    where.forget()
    if where.child(DATASET_JSON).is_file():
        return where
    try:
        others = len(where.files())  # a missing bucket is a StorageError from storage_errors
    except FileNotFoundError:
        others = 0
    held = f" (it holds {others} other objects)" if others else ""
    msg = f"no studkit dataset at {where.url}: it has no {DATASET_JSON}{held}"
    raise DatasetNotFoundError(msg)


def _named(source: str | os.PathLike[str]) -> Path:
    """A local folder, or a name under $STUDKIT_HOME/datasets (from the Hub if catalogued)."""
    path = Path(source).expanduser()
    if path.is_dir():
        return _folder(path)
    text = os.fspath(source)
    parsed = _parse_name(text) if not isinstance(source, Path) else None
    home = studkit_home() / "datasets"
    if parsed is None:
        msg = f"no dataset folder {path} (and {text!r} is not a dataset name like stud@1.0.0)"
        raise DatasetNotFoundError(msg)
    name, version = parsed
    folder = home / name
    versions = _versions(folder) if folder.is_dir() else []
    if not versions:
        return _remote(name, version, home, path)
    if version is None:
        version = versions[-1]
    elif (picked := _pick(versions, version)) is not None:
        version = picked
    else:
        msg = (
            f"no version {version} of dataset {name!r} under {folder}; "
            f"available: {', '.join(versions)}"
        )
        raise DatasetNotFoundError(msg)
    return _folder(folder / version)


def resolve_source(source: Source, *, revision: str | None = None) -> Path | Location:
    """The dataset's local folder (a Path) or, for a remote URL, its Location.

    `source`: a folder, a name (`stud`, `stud@1.0.0`, `stud==1.*`), `hf://NS/NAME[@REV]`
    (downloaded and verified), `hf://datasets/NS/NAME[@REV]` or any fsspec URL (read in place),
    `file://...` (a local folder), or a Location. `revision` is the Hub revision of an `hf://`
    source (a tag like v1.0.0).
    """
    if isinstance(source, Location):
        return _at(source)
    if isinstance(source, str) and is_url(source):
        if source.startswith(HUB_PREFIX) and not source.startswith(HUB_DATASETS_PREFIX):
            return _hub(source, revision)
        if source.startswith(HUB_DATASETS_PREFIX):
            source = _hub_url(source, revision)
        return _at(locate(source))
    return _named(source)


def resolve_dataset(source: Source, *, revision: str | None = None) -> Path:
    """The local folder of a dataset given as a folder, a name, a Hub id or a `file://` URL.

    For commands that read local folders only; a remote URL is refused in one line (`studkit.load`,
    `studkit validate` and `studkit info` read those: :func:`resolve_source`).
    """
    found = resolve_source(source, revision=revision)
    if isinstance(found, Location):
        msg = (
            f"{found.url}: this command reads local dataset folders only; copy the dataset to a "
            "local folder first (studkit.load, studkit validate and studkit info read URLs)"
        )
        raise UsageError(msg)
    return found

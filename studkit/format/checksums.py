"""`checksums.sha256` in the `sha256sum -c` format: one line per other file of the dataset."""

from __future__ import annotations

from pathlib import Path

from studkit.format.layout import CHECKSUMS
from studkit.sources.hashing import sha256_file


def write_checksums(root: Path) -> None:
    """Hash every file under root except the checksum file itself, sorted by path."""
    files = sorted(
        p.relative_to(root).as_posix()
        for p in root.rglob("*")
        if p.is_file() and p.name != CHECKSUMS
    )
    lines = [f"{sha256_file(root / f)}  {f}\n" for f in files]
    (root / CHECKSUMS).write_text("".join(lines), encoding="utf-8")


def read_checksums(path: Path) -> dict[str, str]:
    """{relative path: sha256} from a checksum file (raises ValueError on a malformed line)."""
    return parse_checksums(path.read_text("utf-8"), str(path))


def parse_checksums(text: str, where: str) -> dict[str, str]:
    """{relative path: sha256} from a checksum file's text; `where` names it in the ValueError
    a malformed line raises."""
    out: dict[str, str] = {}
    for n, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        digest, sep, name = line.partition("  ")
        if not sep or len(digest) != 64:
            msg = f"{where}: line {n} is not '<sha256>  <path>'"
            raise ValueError(msg)
        out[name.removeprefix("*")] = digest
    return out

"""`studkit publish`: validate, plan, upload in one commit, verify the remote files, then tag.

The tag `v{version}` is created only after every remote file matched checksums.sha256, so a
failed or partial upload never leaves a tag behind; an existing tag is never moved.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from studkit.constants import hub_endpoint, hub_token
from studkit.errors import PublishError
from studkit.format.checksums import read_checksums
from studkit.format.layout import CHECKSUMS, Layout
from studkit.format.metadata import read_metadata
from studkit.hub.client import api, hf, hub_errors, parse_repo_id
from studkit.hub.verify import Expected, expected_files, remote_mismatches


@dataclass(frozen=True)
class PublishPlan:
    """What a publish would do: which files, how many bytes, where, under which tag."""

    root: Path
    repo_id: str
    endpoint: str
    name: str
    version: str
    tag: str
    revision: str
    files: dict[str, Expected]
    private: bool
    create_pr: bool

    @property
    def total_bytes(self) -> int:
        return sum(e.size for e in self.files.values())

    def lines(self) -> list[str]:
        tag = "no tag (--create-pr: tag after merging)" if self.create_pr else f"tag {self.tag}"
        out = [
            f"publish {self.name} {self.version} from {self.root}",
            f"  to {self.endpoint}/datasets/{self.repo_id} "
            f"({'private' if self.private else 'public'}), revision {self.revision}, {tag}",
            f"  {len(self.files)} files, {self.total_bytes} bytes",
        ]
        out += [f"  {e.size:>12}  {path}" for path, e in sorted(self.files.items())]
        return out


@dataclass(frozen=True)
class PublishResult:
    plan: PublishPlan
    commit: str
    commit_url: str
    pr_url: str | None


def _validated(root: Path) -> None:
    from studkit.validate import validate_dataset

    report = validate_dataset(root)
    if not report.ok:
        first = report.errors[0]
        msg = (
            f"{root} does not validate ({report.summary_line()}; first: {first}); "
            "run `studkit validate` and convert again"
        )
        raise PublishError(msg)


def plan_publish(
    root: Path,
    repo_id: str,
    *,
    revision: str = "main",
    private: bool = False,
    create_pr: bool = False,
    endpoint: str | None = None,
) -> PublishPlan:
    """Check the repo id and the dataset (it must validate) and list what would be uploaded."""
    rid = parse_repo_id(repo_id)
    _validated(root)
    meta = read_metadata(root)
    files = expected_files(root)
    missing = sorted(set(read_checksums(Layout(root).checksums)) - set(files))
    if missing:  # pragma: no cover - validate reports this first
        msg = f"{root}: files listed in {CHECKSUMS} are missing: {', '.join(missing)}"
        raise PublishError(msg)
    return PublishPlan(
        root=root,
        repo_id=rid,
        endpoint=(endpoint or hub_endpoint()).rstrip("/"),
        name=meta["name"],
        version=meta["version"],
        tag=f"v{meta['version']}",
        revision=revision,
        files=files,
        private=private,
        create_pr=create_pr,
    )


def _token(token: str | None) -> str:
    found = token or hub_token() or hf().get_token()
    if not found:
        msg = "no Hugging Face token: set HF_TOKEN or run `hf auth login`"
        raise PublishError(msg)
    return str(found)


def _preflight(client: Any, plan: PublishPlan) -> None:
    """Refuse a branch that does not exist, and a tag that exists: with the same content
    (already published) or with other content (never moved)."""
    try:
        refs = client.list_repo_refs(plan.repo_id, repo_type="dataset")
    except hf().errors.RepositoryNotFoundError:
        refs = None
    branches = {b.name for b in refs.branches} if refs is not None else {"main"}
    if plan.revision not in branches:
        msg = (
            f"{plan.repo_id}: no revision {plan.revision!r} at {plan.endpoint}; "
            f"branches: {', '.join(sorted(branches))}"
        )
        raise PublishError(msg)
    if refs is None or not any(t.name == plan.tag for t in refs.tags):
        return
    bad = remote_mismatches(client, plan.repo_id, plan.tag, plan.files)
    where = f"{plan.repo_id}@{plan.tag}"
    if bad:
        msg = (
            f"{where} already exists with other content ({bad[0]}); tags are never moved: "
            "convert with a new --version"
        )
    else:
        msg = f"{where} is already published with this content; nothing to do"
    raise PublishError(msg)


def _upload(client: Any, plan: PublishPlan) -> tuple[str, str, str | None]:
    """One commit of the whole folder; huggingface_hub batches, hashes and uploads in parallel
    (LFS or Xet as the Hub decides), with progress bars. Files of an older version that are not
    in this one are deleted in the same commit (.gitattributes is kept)."""
    message = f"studkit: {plan.name} {plan.version}"
    info = client.upload_folder(
        repo_id=plan.repo_id,
        folder_path=plan.root,
        repo_type="dataset",
        revision=plan.revision,
        create_pr=plan.create_pr,
        commit_message=message,
        commit_description=f"{len(plan.files)} files, {plan.total_bytes} bytes",
        delete_patterns=["*", "**/*"],
    )
    return str(info.oid), str(info.commit_url), info.pr_url


def publish(plan: PublishPlan, *, token: str | None = None, progress: bool = True) -> PublishResult:
    """Create the repository if missing, upload, verify every remote file, then tag."""
    secret = _token(token)
    client = api(plan.endpoint, secret)
    if not progress:
        hf().utils.disable_progress_bars()
    with hub_errors(plan.repo_id, plan.endpoint, plan.revision):
        client.whoami()
        _preflight(client, plan)
        client.create_repo(plan.repo_id, repo_type="dataset", private=plan.private, exist_ok=True)
        sha, url, pr_url = _upload(client, plan)
        bad = remote_mismatches(client, plan.repo_id, sha, plan.files)
        if bad:
            msg = (
                f"{plan.repo_id}: the uploaded files do not match {CHECKSUMS} ({bad[0]}); "
                f"commit {sha[:12]} was not tagged"
            )
            raise PublishError(msg)
        if not plan.create_pr:
            client.create_tag(
                plan.repo_id,
                tag=plan.tag,
                revision=sha,
                repo_type="dataset",
                tag_message=f"{plan.name} {plan.version}",
            )
    return PublishResult(plan, sha, url, pr_url)

"""Recordings in, one dataset version out: discover, convert each recording, split, write.

Each recording converts independently (`studkit.recording.convert_recording`), in parallel
processes with `jobs > 1` or as Ray tasks with `executor="ray"` (`studkit.executors`); only the
per-recording results come back, and the dataset is written here the same way whichever
executor made them. The dataset is staged beside the target and renamed into place, so it
appears whole or not at all.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import uuid
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from studkit._version import __version__
from studkit.card import render_card
from studkit.constants import SPLITS, studkit_home
from studkit.diff import check_replacement
from studkit.errors import (
    DatasetWriteError,
    OutputExistsError,
    RecordingError,
    StudkitError,
    UsageError,
)
from studkit.executors import Executor, TaskFailure, run_map
from studkit.format.checksums import write_checksums
from studkit.format.layout import Layout
from studkit.format.metadata import created_timestamp, dump_json, format_block
from studkit.format.schema import ShardSpec, field_descriptions
from studkit.format.shards import DEFAULT_MAX_SHARD_ROWS, Piece, write_split
from studkit.profiles import Profile
from studkit.recording import RecordingResult, SampleOptions, convert_recording
from studkit.remote_write import check_remote_replacement, check_target, publish_remote
from studkit.sources.base import Reason
from studkit.sources.discover import RecordingInput, discover
from studkit.sources.fetch import local_copy
from studkit.splits import DROPPED, SplitMethod, SplitSettings, assign_splits
from studkit.stats import covered, split_statistics
from studkit.store import Location, is_url, locate

SEMVER_CHARS = set("0123456789.-+abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ")


@dataclass(frozen=True)
class ConvertOptions:
    """Everything `studkit convert` takes besides its inputs and output."""

    profile: Profile
    name: str = "stud"
    version: str = "1.0.0"
    samples: SampleOptions = field(default_factory=SampleOptions)
    split: SplitSettings = field(default_factory=SplitSettings)
    max_shard_rows: int = DEFAULT_MAX_SHARD_ROWS
    jobs: int = 1
    overwrite: bool = False
    refresh: bool = False
    """Replace an existing version only if its instances and fields are unchanged (`--refresh`)."""
    skip_bad: bool = False
    release_notes: str = ""
    progress: bool = False
    executor: str = "local"
    """Where recordings convert: `local` processes (`jobs` of them) or `ray` tasks."""
    address: str | None = None
    """Ray cluster to join (`auto` or HOST:PORT); None starts a local Ray with `jobs` CPUs."""

    def __post_init__(self) -> None:
        if self.samples.length < 1 or self.samples.stride < 1:
            msg = "--instance-length and --stride must be at least 1"
            raise UsageError(msg)
        if self.max_shard_rows < 1:
            msg = "--max-shard-rows must be at least 1"
            raise UsageError(msg)
        if self.samples.tolerance <= 0:
            msg = "--tolerance must be positive"
            raise UsageError(msg)
        if self.jobs < 1:
            msg = "--jobs must be at least 1"
            raise UsageError(msg)
        self.executor_spec()  # --executor and --address checked here

    def executor_spec(self) -> Executor:
        return Executor(self.executor, jobs=self.jobs, address=self.address)


@dataclass(frozen=True)
class Skipped:
    file: str
    reason: str


@dataclass(frozen=True)
class ConvertResult:
    path: Path
    """The dataset folder; for a remote target, the filesystem's path of it (`bucket/prefix`)."""
    meta: dict[str, Any]
    skipped: list[Skipped]
    url: str | None = None
    """The target's URL when it is remote (`s3://bucket/prefix/1.0.0`)."""

    @property
    def where(self) -> str:
        """Where the dataset went, for messages: the URL, or the folder."""
        return self.url or str(self.path)


def default_output(name: str, version: str) -> Path:
    return studkit_home() / "datasets" / name / version


def _too_short(result: RecordingResult, length: int) -> RecordingError:
    segs = result.segments
    longest = int(np.bincount(segs).max()) if segs.size else 0
    s = result.sync
    msg = (
        f"too short for a single instance of {length} samples: {s.scans_read} scans read, "
        f"{s.accepted} accepted, longest segment {longest} samples"
    )
    return RecordingError(result.info.file, msg)


def _run_one(
    args: tuple[RecordingInput, Profile, SampleOptions, bool],
) -> RecordingResult | RecordingError:
    rec, profile, options, progress = args
    try:
        with local_copy(rec) as local:  # a URL's recording is fetched here, in the worker
            return convert_recording(local, profile, options, progress=progress)
    except RecordingError as err:
        return err


def _task_failure(rec: RecordingInput, failure: TaskFailure) -> RecordingError:
    msg = f"conversion failed on the Ray cluster after {failure.tries} tries: {failure.error}"
    return RecordingError(rec.display, msg)


def convert_all(
    recordings: Sequence[RecordingInput], options: ConvertOptions
) -> tuple[list[RecordingResult], list[Skipped]]:
    """Convert every recording (in parallel with jobs > 1 or on Ray); bad ones raise, or skip
    (skip_bad). A Ray task that failed every try counts as a bad recording."""
    progress = options.progress and options.executor == "local"
    args = [(r, options.profile, options.samples, progress) for r in recordings]
    ran = run_map(_run_one, args, options.executor_spec())
    outcomes = [
        _task_failure(rec, out) if isinstance(out, TaskFailure) else out
        for rec, out in zip(recordings, ran, strict=True)
    ]
    results: list[RecordingResult] = []
    skipped: list[Skipped] = []
    for outcome in outcomes:
        if isinstance(outcome, RecordingResult) and len(outcome.instances) == 0:
            failure: RecordingResult | RecordingError = _too_short(outcome, options.samples.length)
        else:
            failure = outcome
        if isinstance(failure, RecordingError):
            if not options.skip_bad:
                raise failure
            skipped.append(Skipped(failure.path, failure.reason))
        else:
            results.append(failure)
    if not results:
        msg = "no recording could be converted: " + "; ".join(
            f"{s.file}: {s.reason}" for s in skipped
        )
        raise RecordingError("convert", msg)
    return results, skipped


def _counts(
    results: Sequence[RecordingResult], labels: Sequence[np.ndarray[Any, Any]]
) -> dict[str, Any]:
    rejected = {r.value: 0 for r in Reason}
    for res in results:
        for k, v in res.sync.rejected.items():
            rejected[k] = rejected.get(k, 0) + v
    all_labels = np.concatenate(labels) if labels else np.zeros(0, np.int8)
    return {
        "scans_read": sum(r.sync.scans_read for r in results),
        "accepted": sum(r.sync.accepted for r in results),
        "rejected": dict(sorted(rejected.items())),
        "clamped": {
            "low": sum(r.sync.clamped_low for r in results),
            "high": sum(r.sync.clamped_high for r in results),
        },
        "instances": int((all_labels != DROPPED).sum()),
        "instances_per_split": {s: int((all_labels == i).sum()) for i, s in enumerate(SPLITS)},
        "dropped_for_leakage": int((all_labels == DROPPED).sum()),
    }


def shard_spec(options: ConvertOptions, results: Sequence[RecordingResult]) -> ShardSpec:
    """The shard columns: class labels from the profile, scene tags when any source has them."""
    return ShardSpec(
        length=options.samples.length,
        n_sensors=options.profile.n_sensors,
        classes=options.profile.label_kind == "classes",
        scenes=any(r.sync.samples.scene is not None for r in results),
    )


def _train_statistics(
    results: Sequence[RecordingResult],
    labels: Sequence[np.ndarray[Any, Any]],
    length: int,
    profile: Profile,
) -> dict[str, Any]:
    parts = []
    for res, lab in zip(results, labels, strict=True):
        s = res.sync.samples
        mask = covered(res.instances.end[lab == 0], length, len(s))
        values: dict[str, np.ndarray[Any, Any]] = (
            {"action": s.action}
            if s.action is not None
            else {"linear": s.linear, "angular": s.angular}
        )
        parts.append((s.ranges, values, mask))
    return split_statistics(parts, classes=profile.classes, n_sensors=profile.n_sensors)


def build_metadata(
    options: ConvertOptions,
    results: Sequence[RecordingResult],
    labels: Sequence[np.ndarray[Any, Any]],
    splits: dict[str, list[dict[str, Any]]],
) -> dict[str, Any]:
    """dataset.json for the converted results and written shards."""
    p, so, sp = options.profile, options.samples, options.split
    spec = shard_spec(options, results)
    meta: dict[str, Any] = {
        "format": format_block(),
        "name": options.name,
        "version": options.version,
        "created": created_timestamp(),
        "studkit_version": __version__,
        "domain": sorted({r.sync.samples.domain for r in results}),
        "profile": p.to_dict(),
        "instance": {"length": so.length, "stride": so.stride},
        "fields": field_descriptions(
            length=so.length,
            n_sensors=p.n_sensors,
            classes=spec.classes,
            scenes=spec.scenes,
            linear_unit=p.units.get("linear", "m/s"),
            angular_unit=p.units.get("angular", "rad/s"),
        ),
        "labels": {"kind": p.label_kind, **({"classes": list(p.classes)} if p.classes else {})},
        "sync": {
            "method": so.sync.value,
            "tolerance_s": so.tolerance,
            "time_source": so.time_source.value,
            "max_gap_s": so.gap_for(p),
        },
        "split": {
            "method": sp.method.value,
            "seed": sp.seed,
            "ratios": dict(zip(SPLITS, sp.ratios, strict=True)),
            **({"block_size": sp.block_size} if sp.method is SplitMethod.BLOCK else {}),
            "leaks_between_splits": sp.method is SplitMethod.RANDOM,
        },
        "splits": {
            s: {"rows": sum(sh["rows"] for sh in splits[s]), "shards": splits[s]} for s in SPLITS
        },
        "sources": [
            {
                **r.info.to_dict(),
                "scans_read": r.sync.scans_read,
                "accepted": r.sync.accepted,
                **({"notes": list(r.notes)} if r.notes else {}),
            }
            for r in results
        ],
        "counts": _counts(results, labels),
        "statistics": _train_statistics(results, labels, so.length, p),
    }
    if options.release_notes:
        meta["release_notes"] = options.release_notes
    return meta


def write_dataset(
    root: Path,
    options: ConvertOptions,
    results: Sequence[RecordingResult],
    skipped: Sequence[Skipped],
) -> dict[str, Any]:
    """Split and write every file of a dataset under `root` (an empty staging folder)."""
    labels = assign_splits([r.instances for r in results], options.split)
    spec = shard_spec(options, results)

    def write(code: int) -> list[dict[str, Any]]:
        pieces = [
            Piece(res, np.flatnonzero(lab == code).astype(np.int64))
            for res, lab in zip(results, labels, strict=True)
        ]
        pieces = [pc for pc in pieces if pc.positions.size]
        shards = write_split(root, SPLITS[code], pieces, spec=spec, max_rows=options.max_shard_rows)
        return [s.to_dict() for s in shards]

    # The splits are written side by side (pyarrow encodes without the GIL); each file is still
    # written by one thread, in order, so the bytes do not depend on the threading.
    with ThreadPoolExecutor(max_workers=len(SPLITS)) as pool:
        written = list(pool.map(write, range(len(SPLITS))))
    splits = dict(zip(SPLITS, written, strict=True))
    meta = build_metadata(options, results, labels, splits)
    layout = Layout(root)
    report = {
        "studkit_version": __version__,
        "sources": [r.report(options.samples.tolerance) for r in results]
        + [{"file": s.file, "status": "skipped", "reason": s.reason} for s in skipped],
        "counts": meta["counts"],
    }
    dump_json(meta, layout.dataset_json)
    dump_json(report, layout.report)
    layout.card.write_text(render_card(meta), "utf-8")
    write_checksums(root)
    return meta


def publish_dir(stage: Path, target: Path, *, overwrite: bool) -> None:
    """Rename a finished staging folder onto the target, replacing it only with overwrite."""
    if target.exists():
        if not overwrite:
            raise OutputExistsError.at(str(target))
        trash = target.parent / f".{target.name}.old-{uuid.uuid4().hex[:8]}"
        target.rename(trash)
        stage.rename(target)
        shutil.rmtree(trash, ignore_errors=True)
    else:
        stage.rename(target)


def staged(target: Path, fill: Callable[[Path], Any]) -> Any:
    """Run `fill(stage)` in a fresh folder beside `target`; removed again if anything fails."""
    target.parent.mkdir(parents=True, exist_ok=True)
    stage = target.parent / f".{target.name}.partial-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    stage.mkdir()
    try:
        return fill(stage)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise


def _check_version(options: ConvertOptions) -> None:
    if not set(options.version) <= SEMVER_CHARS or options.version.count(".") < 2:
        msg = f"--version {options.version!r} is not a semantic version like 1.0.0"
        raise UsageError(msg)


def _remote_target(output: Path | str | None) -> Location | None:
    """The Location of a URL output on a non-local filesystem, else None (a local folder)."""
    if not isinstance(output, str) or not is_url(output):
        return None
    where = locate(output)
    if where.local_path is not None:
        return None
    if output.startswith("hf://"):
        msg = (
            f"{output}: convert writes to object stores (s3://, gs://, ...), not to the Hub; "
            "convert to a folder, then `studkit publish DIR --repo-id NS/NAME`"
        )
        raise UsageError(msg)
    return where


def _local_target(output: Path | str | None, options: ConvertOptions) -> Path:
    if isinstance(output, str) and is_url(output):
        local = locate(output).local_path
        assert local is not None
        return local.expanduser()
    return Path(output or default_output(options.name, options.version)).expanduser()


def convert(
    inputs: Sequence[Path | str], output: Path | str | None, options: ConvertOptions
) -> ConvertResult:
    """Convert recordings into a dataset at `output` (default: the named dataset home).

    `output` is a folder, or an fsspec URL: `file://` is a local folder; any other
    (`s3://bucket/stud/1.0.0`) is built in a local temporary folder and then published there
    all or nothing (:mod:`studkit.remote_write`, docs/remote.md).
    """
    _check_version(options)
    remote = _remote_target(output)
    if remote is not None:
        return _convert_remote(inputs, remote, options)
    target = _local_target(output, options)
    replace = options.overwrite or options.refresh
    if target.exists() and not replace:
        raise OutputExistsError.at(str(target))
    recordings = discover(list(inputs))
    results, skipped = convert_all(recordings, options)

    def fill(stage: Path) -> dict[str, Any]:
        meta = write_dataset(stage, options, results, skipped)
        if options.refresh and not options.overwrite and target.exists():
            check_replacement(target, stage)
        publish_dir(stage, target, overwrite=replace)
        return meta

    try:
        meta = staged(target, fill)
    except OSError as err:
        if isinstance(err, StudkitError):
            raise
        msg = f"{target}: cannot write the dataset ({err.strerror or err})"
        raise DatasetWriteError(msg) from err
    return ConvertResult(target, meta, list(skipped))


def _convert_remote(
    inputs: Sequence[Path | str], target: Location, options: ConvertOptions
) -> ConvertResult:
    """Build the dataset in a local temporary folder, then publish it at the remote target.

    The target is checked before the recordings are converted (fail fast: unreachable store,
    no credentials, a dataset or foreign objects there) and again just before publishing.
    """
    replace = options.overwrite or options.refresh
    check_target(target, replace=replace)
    recordings = discover(list(inputs))
    results, skipped = convert_all(recordings, options)
    try:
        with tempfile.TemporaryDirectory(prefix="studkit-convert-") as tmp:
            stage = Path(tmp) / target.name
            stage.mkdir()
            meta = write_dataset(stage, options, results, skipped)
            if options.refresh and not options.overwrite:
                check_remote_replacement(target, stage)
            publish_remote(stage, target, replace=replace)
    except OSError as err:
        if isinstance(err, StudkitError):
            raise
        msg = (
            f"{target.url}: cannot publish the dataset ({err.strerror or err}); "
            "no dataset.json was written there"
        )
        raise DatasetWriteError(msg) from err
    return ConvertResult(Path(target.path), meta, list(skipped), url=target.url)

"""`studkit validate DIR|URL`: check a dataset folder against the format, independently of the
writer; `studkit validate BAG...`: report what recordings would give (:mod:`.recordings`).

Every expectation is recomputed here from dataset.json and the files themselves (checksums, shard
names, Arrow schema, per-instance invariants, split leakage, counts), so a bug in the writer shows
up as a finding instead of being reproduced. Shards are read in record batches and checked with
numpy, so memory stays bounded by the batch and one small ledger per recording.

The folder is a local Path or a :class:`~studkit.store.Location` (a dataset behind a URL, read in
place): every file is streamed from the store through sha256 (one listing, then one read per
file), and each shard is then fetched once more, whole, to check its content from memory, so a
remote check holds one shard at a time and reads the dataset twice.

The modules, in the order the data flows through them (:func:`validate_dataset` in
:mod:`.dataset` runs them): :mod:`.folder` reads and hashes the files, :mod:`.metadata` checks
dataset.json and extracts the plan, :mod:`.files` checks the file set, :mod:`.shards` reads each
shard through :mod:`.rows` (per-instance checks, on :mod:`.columns`) into :mod:`.ledger` (ids,
consistency, leakage), :mod:`.counts` checks the counts and statistics; every finding goes to
the collector of :mod:`.report`.
"""

from studkit.validate.dataset import validate_dataset
from studkit.validate.report import MAX_PER_CHECK as MAX_PER_CHECK
from studkit.validate.report import Check, Finding, Severity, Summary, ValidationReport

__all__ = ["Check", "Finding", "Severity", "Summary", "ValidationReport", "validate_dataset"]

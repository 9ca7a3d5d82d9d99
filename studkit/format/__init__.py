"""The on-disk format (SPEC.md section 4): layout, Arrow schema, shards, dataset.json, checksums."""

from studkit.format.layout import Layout, shard_name
from studkit.format.schema import arrow_schema, field_descriptions

__all__ = ["Layout", "arrow_schema", "field_descriptions", "shard_name"]

"""Bulk reading of raw messages out of ROS1 and indexed mcap chunks, with rosbags' own index.

rosbags' `AnyReader.messages()` yields one message at a time; for the two hot topics of a long
recording that loop costs more than decoding them. Here the opened reader's index (ROS1 chunk
infos and index entries, mcap chunk and message indexes) picks the chunks, each chunk is read and
decompressed once with rosbags' helpers, and the messages are cut out in bulk, in the order
`messages()` would yield them. Anything not handled (sqlite3, per-message compression, an
unindexed mcap, a record that does not parse) returns None and the caller reads through
`AnyReader.messages()`, which raises rosbags' own error for a damaged bag. Tested equal to
rosbags' reading in tests/test_sources.py.
"""

from __future__ import annotations

import heapq
import struct
from typing import Any

import numpy as np
import numpy.typing as npt
from rosbags.highlevel import AnyReader
from rosbags.interfaces import Connection
from rosbags.rosbag1 import Reader as Reader1
from rosbags.rosbag2.reader import DirectoryReader
from rosbags.rosbag2.storage_mcap import McapReader
from rosbags.rosbag2.storage_mcap import decompress as mcap_decompress

__all__ = ["Raws", "fast_read"]

Raws = tuple[list[bytes], list[int]]
"""One group of connections' raw messages and log times (ns), in the order rosbags yields them."""


class _NoFastPathError(Exception):
    """Something the bulk readers do not handle: read through AnyReader.messages() instead."""


def fast_read(reader: AnyReader, groups: list[list[Connection]]) -> list[Raws] | None:
    """Raw messages of each group of connections, or None to use AnyReader.messages().

    Any surprise (a layout not handled, a record that does not parse) gives None: the generic
    path then reads the bag, and raises rosbags' own error if the bag is damaged.
    """
    owners = {id(c.owner) for g in groups for c in g}
    if len(reader.readers) != 1 or len(owners) != 1:
        return None
    owner = next(c.owner for g in groups for c in g)
    try:
        if isinstance(owner, Reader1):
            return _ros1_raws(owner, groups)
        sources = _mcap_sources(owner, groups)
        return _mcap_raws(sources, len(groups))
    except Exception:  # any failure falls back to rosbags' reader
        return None


def _ros1_raws(bag: Reader1, groups: list[list[Connection]]) -> list[Raws]:
    """ROS1: index entries merged by time per group (as `Reader.messages`), cut chunk by chunk."""
    bio = bag.bio
    if bio is None:
        raise _NoFastPathError
    entries = [
        list(heapq.merge(*(bag.indexes[c.id] for c in g))) if len(g) > 1 else bag.indexes[g[0].id]
        for g in groups
    ]
    out: list[list[bytes]] = [[b""] * len(e) for e in entries]
    chunk_of = [np.fromiter((x.chunk_pos for x in e), np.int64, len(e)) for e in entries]
    offset_of = [np.fromiter((x.offset for x in e), np.int64, len(e)) for e in entries]
    positions = sorted({int(p) for arr in chunk_of for p in np.unique(arr)})
    for pos in positions:
        chunk = bag.chunks[pos]
        _ = bio.seek(chunk.datapos)
        packed = bio.read(chunk.datasize)
        if len(packed) != chunk.datasize:
            raise _NoFastPathError
        data = chunk.decompressor(packed)
        arr = np.frombuffer(data, dtype=np.uint8)
        for g, (where, offs) in enumerate(zip(chunk_of, offset_of, strict=True)):
            k = np.flatnonzero(where == pos)
            if not k.size:
                continue
            starts, lengths = _ros1_records(data, arr, offs[k])
            raws = out[g]
            for i, a, n in zip(k.tolist(), starts.tolist(), lengths.tolist(), strict=True):
                raws[i] = data[a : a + n]
    return [(out[g], [x.time for x in e]) for g, e in enumerate(entries)]


def _u32_at(arr: npt.NDArray[np.uint8], offsets: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    if offsets.size and (offsets.min() < 0 or offsets.max() + 4 > arr.size):
        raise _NoFastPathError
    out: npt.NDArray[np.int64] = (
        arr[offsets[:, None] + np.arange(4)].view("<u4").reshape(-1).astype(np.int64)
    )
    return out


def _ros1_records(
    data: bytes, arr: npt.NDArray[np.uint8], offsets: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """(data start, data length) of the MSGDATA records at `offsets` of a chunk.

    Every record must have the first one's header layout, and its `op` field must say MSGDATA
    (2); anything else (a connection record where rosbags would skip ahead) is left to rosbags.
    """
    header_len = _u32_at(arr, offsets)
    h0 = int(header_len[0])
    if not (header_len == h0).all():
        raise _NoFastPathError
    first = int(offsets[0]) + 4
    header = data[first : first + h0]
    op_at = -1
    at = 0
    while at + 4 <= len(header):
        flen = int.from_bytes(header[at : at + 4], "little")
        field = header[at + 4 : at + 4 + flen]
        if field.startswith(b"op="):
            op_at = at + 4 + 3
        at += 4 + flen
    if op_at < 0 or at != len(header):
        raise _NoFastPathError
    ops = arr[offsets + 4 + op_at] if (offsets + 4 + op_at).max() < arr.size else None
    if ops is None or not (ops == 2).all():
        raise _NoFastPathError
    lengths = _u32_at(arr, offsets + 4 + h0)
    starts = offsets + 8 + h0
    if (starts + lengths).max() > arr.size:
        raise _NoFastPathError
    return starts, lengths


def _mcap_sources(
    owner: object, groups: list[list[Connection]]
) -> list[tuple[McapReader, dict[int, int]]]:
    """The mcap storages to read, each with {storage channel id: group}, as rosbags maps them."""
    if isinstance(owner, McapReader):
        return [(owner, {c.id: g for g, conns in enumerate(groups) for c in conns})]
    if not isinstance(owner, DirectoryReader) or owner.metadata.compression_mode == "message":
        raise _NoFastPathError
    wanted = [(g, c) for g, conns in enumerate(groups) for c in conns]
    sources: list[tuple[McapReader, dict[int, int]]] = []
    for storage in owner.storages:
        if not isinstance(storage, McapReader):
            raise _NoFastPathError
        cmap: dict[int, int] = {}
        for x in storage.connections:
            match = next(
                (
                    g
                    for g, y in wanted
                    if y.topic == x.topic
                    and y.msgtype == x.msgtype
                    and y.ext == x.ext
                    and (not x.digest or not y.digest or y.digest == x.digest)
                ),
                None,
            )
            if match is not None:
                cmap[x.id] = match
        sources.append((storage, cmap))
    return sources


_MCAP_RECORD = struct.Struct("<BQ")
_MCAP_MESSAGE = struct.Struct("<HIQ")
_U8_8 = np.arange(8)


def _u64_at(arr: npt.NDArray[np.uint8], offsets: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    if offsets.size and (offsets.min() < 0 or offsets.max() + 8 > arr.size):
        raise _NoFastPathError
    out: npt.NDArray[np.int64] = (
        arr[offsets[:, None] + _U8_8].view("<u8").reshape(-1).astype(np.int64)
    )
    return out


def _scan_records(data: bytes, start: int, stop: int) -> list[tuple[int, int]]:
    """(offset, size) of every record in data[start:stop], which must hold whole records."""
    out = []
    pos = start
    while pos < stop:
        _, size = _MCAP_RECORD.unpack_from(data, pos)
        out.append((pos, size))
        pos += 9 + size
    if pos != stop:
        raise _NoFastPathError
    return out


def _chunk_by_index(
    bio: Any, chunk: Any, data: bytes
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """(channel, log time, record offset) of every message of a decompressed chunk, from the
    chunk's message indexes; checked to cover every message record a full scan would find."""
    arr = np.frombuffer(data, dtype=np.uint8)
    index_at = sorted(chunk.message_index_offsets.values())
    if not index_at:
        none = np.zeros(0, np.int64)
        return none, none, none
    _ = bio.seek(index_at[0])
    block = bio.read(chunk.message_index_length)
    if len(block) != chunk.message_index_length:
        raise _NoFastPathError
    offs: list[npt.NDArray[np.int64]] = []
    pos = 0
    while pos < len(block):
        op, size = _MCAP_RECORD.unpack_from(block, pos)
        if op == 0x07:
            n = int.from_bytes(block[pos + 11 : pos + 15], "little")
            pairs = np.frombuffer(block, dtype="<u8", count=n // 8, offset=pos + 15)
            offs.append(pairs[1::2].astype(np.int64))
        pos += 9 + size
    if pos != len(block):
        raise _NoFastPathError
    at = np.sort(np.concatenate(offs)) if offs else np.zeros(0, np.int64)
    if at.size:
        if int(at[-1]) + 31 > arr.size or (arr[at] != 0x05).any():
            raise _NoFastPathError
        size = _u64_at(arr, at + 1)
        if (size < 22).any():
            raise _NoFastPathError
        end = at + 9 + size
        # Whatever lies between indexed messages must be whole records, none of them a message.
        between = np.flatnonzero(end[:-1] != at[1:])
        gaps = [(0, int(at[0]))]
        gaps += list(zip(end[between].tolist(), at[between + 1].tolist(), strict=True))
        gaps.append((int(end[-1]), len(data)))
        for a, b in gaps:
            if b < a or any(data[p] == 0x05 for p, _ in _scan_records(data, a, b)):
                raise _NoFastPathError
    elif any(data[p] == 0x05 for p, _ in _scan_records(data, 0, len(data))):
        raise _NoFastPathError
    cid = arr[at[:, None] + np.arange(9, 11)].view("<u2").reshape(-1).astype(np.int64)
    log_time = _u64_at(arr, at + 15)
    return cid, log_time, at


def _mcap_raws(sources: list[tuple[McapReader, dict[int, int]]], n_groups: int) -> list[Raws]:
    """Indexed mcap: every chunk read once, messages ordered as `McapReader.messages` orders them
    (by log time, then chunk offset, then place in the chunk), storages one after the other."""
    out: list[Raws] = [([], []) for _ in range(n_groups)]
    for storage, cmap in sources:
        bio = storage.bio
        if bio is None or not storage.chunks:
            raise _NoFastPathError
        keys: list[list[npt.NDArray[np.int64]]] = [[] for _ in range(n_groups)]
        raws: list[list[bytes]] = [[] for _ in range(n_groups)]
        wanted = np.array(sorted(cmap), dtype=np.int64)
        group_of = np.array([cmap[int(c)] for c in wanted], dtype=np.int64)
        for chunk in storage.chunks:
            if not any(chunk.channel_count.get(cid, 0) for cid in cmap):
                continue
            _ = bio.seek(chunk.chunk_start_offset + 9 + 24)
            crc = int.from_bytes(bio.read(4), "little")
            _ = bio.seek(chunk.chunk_start_offset + 9 + 40 + len(chunk.compression))
            packed = bio.read(chunk.compressed_size)
            if len(packed) != chunk.compressed_size:
                raise _NoFastPathError
            data = mcap_decompress(packed, chunk.compression, chunk.uncompressed_size, crc)
            cid, log_time, at = _chunk_by_index(bio, chunk, data)
            sizes = _u64_at(np.frombuffer(data, dtype=np.uint8), at + 1)
            first, last = chunk.message_start_time, chunk.message_end_time
            keep = np.isin(cid, wanted) & (log_time >= first) & (log_time <= last)
            slot = np.searchsorted(wanted, cid[keep])
            groups = group_of[slot] if slot.size else slot
            for g in range(n_groups):
                sel = np.flatnonzero(keep)[groups == g]
                if not sel.size:
                    continue
                starts = (at[sel] + 31).tolist()
                stops = (at[sel] + 9 + sizes[sel]).tolist()
                raws[g].extend(data[a:b] for a, b in zip(starts, stops, strict=True))
                keys[g].append(
                    np.stack(
                        [log_time[sel], np.full(sel.size, chunk.chunk_start_offset), at[sel]],
                        axis=1,
                    )
                )
        for g in range(n_groups):
            if not keys[g]:
                continue
            k = np.concatenate(keys[g])
            order = np.lexsort((k[:, 2], k[:, 1], k[:, 0]))
            if (order == np.arange(order.size)).all():
                out[g][0].extend(raws[g])
            else:
                out[g][0].extend(raws[g][i] for i in order.tolist())
            out[g][1].extend(k[order, 0].tolist())
    return out

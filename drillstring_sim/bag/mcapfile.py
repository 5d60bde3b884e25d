"""Low-level MCAP writing shared by :class:`~drillstring_sim.bag.writer.BagWriter` and
:func:`~drillstring_sim.bag.repair.finish_in_place`: chunks with message indexes, and the
closing sequence (rosbag2 metadata record, DataEnd, summary, footer).

The writer keeps nothing per chunk in memory but seven integers (:class:`ChunkTable`): the
message index offsets of a chunk are read back from the file when the summary is written, so a
recording of hours does not grow the process (mcap's own ``Writer`` keeps a full ``ChunkIndex``
object per chunk, about 2 kB with two dozen channels: 8 MiB per hour of 1 s chunks).
"""

from __future__ import annotations

import struct
import sys
import zlib
from array import array
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import IO, Any

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

try:
    import zstandard
except ImportError:  # pragma: no cover - a dependency of mcap here
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None

MAGIC = b"\x89MCAP0\r\n"
_LITTLE_ENDIAN = sys.byteorder == "little"
# Message record: opcode, record length, then channel id, sequence, log time, publish time
_MESSAGE_HEADER = struct.Struct("<BQHIQQ")
_MESSAGE_FIELDS = 2 + 4 + 8 + 8
_PREFIX = 9


def record_bytes(*records: Any) -> bytes:
    """Serialised MCAP records."""
    builder = RecordBuilder()
    for rec in records:
        rec.write(builder)
    return builder.end()


@dataclass
class OpenChunk:
    """Messages of the chunk being built, with their per-channel message index.

    Once closed (no more :meth:`add`), :meth:`data` hands out its records; it may then be
    compressed by :func:`chunk_and_indexes` in any thread (nothing in it changes any more).
    """

    builder: RecordBuilder = field(default_factory=RecordBuilder)
    start_ns: int = 0
    end_ns: int = 0
    count: int = 0
    # per channel: (log time, offset in the chunk) pairs, flat, as the MessageIndex record
    # stores them (an array of unsigned 64-bit integers is written with one tobytes())
    index: dict[int, array] = field(default_factory=dict)
    _data: bytes | None = None

    def add(self, message: Message) -> None:
        """Append one message."""
        self.add_message(message.channel_id, message.log_time, message.publish_time, message.data)

    def add_message(self, channel_id: int, log_time: int, publish_time: int, data: bytes) -> None:
        """Append one message (sequence 0): the bytes of ``mcap.records.Message.write`` with one
        header ``pack``, about a fifth of its cost (the recorder writes every message of every
        period in the stepping thread)."""
        if self._data is not None:
            raise RuntimeError("OpenChunk.add after data(): the chunk is closed")
        if self.count == 0:
            self.start_ns = self.end_ns = log_time
        elif log_time < self.start_ns:
            self.start_ns = log_time
        elif log_time > self.end_ns:
            self.end_ns = log_time
        entries = self.index.get(channel_id)
        if entries is None:
            entries = self.index[channel_id] = array("Q")
        builder = self.builder
        entries.append(log_time)
        entries.append(builder.count)
        builder.write(
            _MESSAGE_HEADER.pack(
                Opcode.MESSAGE, _MESSAGE_FIELDS + len(data), channel_id, 0, log_time, publish_time
            )
        )
        builder.write(data)
        self.count += 1

    @property
    def size(self) -> int:
        """Uncompressed bytes so far."""
        return self.builder.count if self._data is None else len(self._data)

    def data(self) -> bytes:
        """The chunk's records (uncompressed); closes the chunk (the first call)."""
        if self._data is None:
            self._data = self.builder.end()
        return self._data


def message_index_bytes(channel_id: int, entries: array) -> bytes:
    """One MessageIndex record (the same bytes as ``mcap.records.MessageIndex.write``) from a
    flat array of (log time, offset) pairs: one ``tobytes`` instead of 16 bytes per message
    packed in Python (a 1 kHz chunk of 1 s holds thousands)."""
    flat = entries if _LITTLE_ENDIAN else _byteswapped(entries)
    body = flat.tobytes()
    return (
        struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 2 + 4 + len(body), channel_id, len(body)) + body
    )


def _byteswapped(entries: array) -> array:  # pragma: no cover - big-endian hosts only
    out = array("Q", entries)
    out.byteswap()
    return out


def compress(data: bytes, compression: str) -> bytes:
    """Chunk data compressed as MCAP names it (``""``, ``"zstd"``, ``"lz4"``)."""
    if compression == "zstd":
        if zstandard is None:  # pragma: no cover
            raise RuntimeError("zstd compression needs the zstandard package")
        return zstandard.compress(data)
    if compression == "lz4":
        if lz4_frame is None:  # pragma: no cover
            raise RuntimeError("lz4 compression needs the lz4 package")
        return lz4_frame.compress(data)
    return data


def chunk_and_indexes(chunk: OpenChunk, compression: str) -> tuple[bytes, int, int, int]:
    """(chunk record + its message index records, chunk record length, compressed size,
    uncompressed size). Safe outside the writer's lock once ``chunk.data()`` was called under
    it (zstd and lz4 release the GIL while they compress)."""
    data = chunk.data()
    packed = compress(data, compression)
    record = record_bytes(
        Chunk(
            compression=compression,
            data=packed,
            message_start_time=chunk.start_ns,
            message_end_time=chunk.end_ns,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        )
    )
    indexes = b"".join(
        message_index_bytes(cid, entries) for cid, entries in sorted(chunk.index.items())
    )
    return record + indexes, len(record), len(packed), len(data)


class ChunkTable:
    """Seven integers per written chunk: start, end, offset, record length, message index
    length, compressed size, uncompressed size; plus its compression name."""

    FIELDS = 7

    def __init__(self, compression: str) -> None:
        self.compression = compression
        self._data = array("q")

    def __len__(self) -> int:
        return len(self._data) // self.FIELDS

    def add(
        self,
        start_ns: int,
        end_ns: int,
        offset: int,
        length: int,
        index_length: int,
        compressed: int,
        uncompressed: int,
    ) -> None:
        """Note one chunk."""
        self._data.extend(
            (start_ns, end_ns, offset, length, index_length, compressed, uncompressed)
        )

    def chunk_indexes(self, stream: IO[bytes]) -> list[ChunkIndex]:
        """ChunkIndex records, the message index offsets read back from ``stream`` (the file
        opened for reading)."""
        out = []
        d = self._data
        for i in range(len(self)):
            start, end, offset, length, mi_length, compressed, uncompressed = d[
                i * self.FIELDS : (i + 1) * self.FIELDS
            ]
            offsets = {}
            if mi_length:
                stream.seek(offset + length)
                blob = stream.read(mi_length)
                pos = 0
                while pos + _PREFIX <= len(blob):
                    (rec_len,) = struct.unpack_from("<Q", blob, pos + 1)
                    (cid,) = struct.unpack_from("<H", blob, pos + _PREFIX)
                    offsets[cid] = offset + length + pos
                    pos += _PREFIX + rec_len
            out.append(
                ChunkIndex(
                    message_start_time=start,
                    message_end_time=end,
                    chunk_start_offset=offset,
                    chunk_length=length,
                    message_index_offsets=offsets,
                    message_index_length=mi_length,
                    compression=self.compression,
                    compressed_size=compressed,
                    uncompressed_size=uncompressed,
                )
            )
        return out


def closing_bytes(
    start: int,
    *,
    schemas: Iterable[Schema],
    channels: Iterable[Channel],
    statistics: Statistics,
    chunk_indexes: list[ChunkIndex],
    rosbag2_metadata_yaml: str,
) -> bytes:
    """What ends an MCAP file whose data section ends (so far) at ``start``: the ``rosbag2``
    metadata record, DataEnd, the summary (schemas, channels, statistics, chunk and metadata
    indexes, summary offsets), the footer with the summary CRC, and the magic."""
    head = RecordBuilder()
    Metadata(name="rosbag2", metadata={"serialized_metadata": rosbag2_metadata_yaml}).write(head)
    meta_length = head.count
    DataEnd(data_section_crc=0).write(head)
    summary_start = start + head.count
    body = RecordBuilder()
    offsets: list[SummaryOffset] = []
    groups: list[tuple[Opcode, list[Any]]] = [
        (Opcode.SCHEMA, list(schemas)),
        (Opcode.CHANNEL, list(channels)),
        (Opcode.STATISTICS, [statistics]),
        (Opcode.CHUNK_INDEX, chunk_indexes),
        (Opcode.METADATA_INDEX, [MetadataIndex(offset=start, length=meta_length, name="rosbag2")]),
    ]
    for opcode, records in groups:
        group_start = body.count
        for rec in records:
            rec.write(body)
        offsets.append(
            SummaryOffset(
                group_opcode=opcode,
                group_start=summary_start + group_start,
                group_length=body.count - group_start,
            )
        )
    summary_offset_start = summary_start + body.count
    for off in offsets:
        off.write(body)
    summary = body.end()
    crc = zlib.crc32(summary)
    crc = zlib.crc32(
        struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start), crc
    )
    footer = record_bytes(
        Footer(
            summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc
        )
    )
    return head.end() + summary + footer + MAGIC

"""Record-level MCAP access with integrity checks, shared by the reader, ``bag info --check``
and repair.

An MCAP file is the magic, a data section of records (``opcode u8, length u64, body``), an
optional summary section and a footer, then the magic again. This module reads those records
itself (with ``mcap``'s record classes for the bodies) so that it can

- read a *finished* file through its summary: the summary CRC of the footer is checked, every
  chunk is found through its chunk index, decompressed and checked against its CRC; a bad
  chunk raises :class:`BagCorruptError` naming the chunk, its byte offset and its log-time
  range (:func:`read_finished`, :func:`iter_chunk_records`);
- verify a file whole (:func:`check_file`): structure of the data section, every chunk CRC,
  every message index against its chunk, the statistics and the summary CRC;
- scan a damaged or unfinished file front to back (:func:`scan`), keeping every good chunk,
  skipping bad ones (by their length, or by searching the next valid chunk when the length is
  damaged) and stopping at a torn tail, for :mod:`.repair`.

Nothing here knows about drill strings or ROS.
"""

from __future__ import annotations

import datetime as _dt
import mmap
import struct
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary

from .errors import BagCorruptError, BagReadError

try:  # the decompressor mcap uses; its errors mean a damaged chunk
    from zstandard import ZstdError as _ZstdError
except ImportError:  # pragma: no cover - zstandard is a dependency of mcap here
    _ZstdError = ValueError

MAGIC = b"\x89MCAP0\r\n"
_PREFIX = 9  # opcode (1) + length (8)
_FOOTER_RECORD = _PREFIX + 8 + 8 + 4
_COMPRESSIONS = ("", "zstd", "lz4")
_KNOWN_OPCODES = frozenset(int(o) for o in Opcode)

# Anything decoding damaged or truncated bytes can raise.
DECODE_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    ValueError,
    RuntimeError,
    EOFError,
    zlib.error,
    _ZstdError,
    UnicodeDecodeError,
    KeyError,
    IndexError,
)


class _Bad(Exception):
    """A record or chunk that cannot be used; the message says why."""


class _ExactStream(ReadDataStream):
    """A ReadDataStream that raises on a short read (mcap's returns fewer bytes silently)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise _Bad(f"record body ends {length - len(data)} bytes early")
        return data


def _parse_body(opcode: int, body: bytes) -> Any:
    """The record of one opcode from its body; None for an unknown opcode."""
    stream = _ExactStream(BytesIO(body))
    parsers: dict[int, Any] = {
        Opcode.HEADER: Header.read,
        Opcode.FOOTER: Footer.read,
        Opcode.SCHEMA: Schema.read,
        Opcode.CHANNEL: Channel.read,
        Opcode.CHUNK: Chunk.read,
        Opcode.MESSAGE_INDEX: MessageIndex.read,
        Opcode.CHUNK_INDEX: ChunkIndex.read,
        Opcode.ATTACHMENT_INDEX: AttachmentIndex.read,
        Opcode.STATISTICS: Statistics.read,
        Opcode.METADATA: Metadata.read,
        Opcode.METADATA_INDEX: MetadataIndex.read,
        Opcode.SUMMARY_OFFSET: SummaryOffset.read,
        Opcode.DATA_END: DataEnd.read,
    }
    if opcode == Opcode.MESSAGE:
        return Message.read(stream, len(body))
    parser = parsers.get(opcode)
    if parser is None:
        return None
    try:
        record = parser(stream)
    except _Bad:
        raise
    except DECODE_ERRORS as exc:
        raise _Bad(f"undecodable {Opcode(opcode).name} record ({type(exc).__name__})") from exc
    if stream.count != len(body):
        raise _Bad(f"{Opcode(opcode).name} record length disagrees with its content")
    return record


def _record_at(buf: Any, pos: int, end: int) -> tuple[int, int, bytes]:
    """(opcode, body length, body) of the record at ``pos``; _Bad when it runs past ``end``."""
    if pos + _PREFIX > end:
        raise _Bad(f"record header at byte {pos} is cut off")
    opcode = buf[pos]
    (length,) = struct.unpack_from("<Q", buf, pos + 1)
    if pos + _PREFIX + length > end:
        raise _Bad(f"record at byte {pos} claims {length} bytes, past the end of the data")
    return opcode, length, bytes(buf[pos + _PREFIX : pos + _PREFIX + length])


def decode_chunk(chunk: Chunk) -> list[tuple[int, Any]]:
    """(offset in the uncompressed chunk, record) of every record of a chunk.

    Decompresses, checks the size and the CRC, parses the inner records; raises _Bad.
    """
    if chunk.compression not in _COMPRESSIONS:
        raise _Bad(f"unknown compression {chunk.compression!r}")
    try:
        stream, size = get_chunk_data_stream(chunk, validate_crc=True)
        data = stream.read(size) if size else b""
    except DECODE_ERRORS as exc:
        if "crc" in type(exc).__name__.lower():
            raise _Bad(f"CRC mismatch (stored 0x{chunk.uncompressed_crc:08x})") from exc
        raise _Bad(f"cannot decompress ({type(exc).__name__}: {exc})") from exc
    if len(data) != chunk.uncompressed_size:
        raise _Bad(f"decompressed to {len(data)} bytes, header says {chunk.uncompressed_size}")
    records: list[tuple[int, Any]] = []
    pos = 0
    while pos < len(data):
        opcode, length, body = _record_at(data, pos, len(data))
        if opcode not in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
            raise _Bad(f"unexpected record opcode 0x{opcode:02x} inside the chunk")
        records.append((pos, _parse_body(opcode, body)))
        pos += _PREFIX + length
    return records


def _chunk_at(buf: Any, pos: int, end: int) -> tuple[Chunk, int]:
    """The Chunk record at ``pos`` (header consistent with its length) and its total length."""
    opcode, length, body = _record_at(buf, pos, end)
    if opcode != Opcode.CHUNK:
        raise _Bad(f"no chunk record at byte {pos} (opcode 0x{opcode:02x})")
    chunk = _parse_body(opcode, body)
    return chunk, _PREFIX + length


# -- finished files --------------------------------------------------------------------------


@contextmanager
def mapped(path: Path) -> Iterator[Any]:
    """The file's bytes (an mmap, or ``b""`` for an empty file); BagReadError if unreadable."""
    try:
        with path.open("rb") as f:
            size = path.stat().st_size
            if size == 0:
                yield b""
                return
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                yield mm
    except OSError as exc:
        raise BagReadError(f"cannot read {str(path)!r}: {exc.strerror or exc}") from exc


def has_magic(buf: Any) -> bool:
    """Whether the bytes start with the MCAP magic."""
    return len(buf) >= len(MAGIC) and bytes(buf[: len(MAGIC)]) == MAGIC


@dataclass
class Finished:
    """The summary of a finished file and where its sections are."""

    summary: Summary
    data_end: int  # offset where the summary (or the footer) starts
    footer_at: int


def _not_finished(path: Path, why: str) -> BagReadError:
    return BagReadError(
        f"{str(path)!r} is not a finished MCAP file ({why}); if its writer was killed or "
        "stopped on an error, run `drillstring-sim bag repair` on the bag folder"
    )


def read_finished(path: Path, buf: Any) -> Finished:
    """Footer and summary of a finished file, with the summary CRC checked.

    BagReadError when the file has no magic, footer or summary (unfinished); BagCorruptError
    when the summary section fails its CRC or does not parse.
    """
    n = len(buf)
    if not has_magic(buf):
        raise BagReadError(f"{str(path)!r} is not an MCAP file (no MCAP magic at its start)")
    footer_at = n - len(MAGIC) - _FOOTER_RECORD
    if footer_at < len(MAGIC) or bytes(buf[n - len(MAGIC) :]) != MAGIC:
        raise _not_finished(path, "no footer")
    try:
        opcode, _, body = _record_at(buf, footer_at, n - len(MAGIC))
        if opcode != Opcode.FOOTER:
            raise _Bad("no footer record")
        footer = _parse_body(opcode, body)
    except _Bad as exc:
        raise _not_finished(path, str(exc)) from None
    start = footer.summary_start
    if start == 0:
        raise _not_finished(path, "it has no summary section")
    if not len(MAGIC) <= start <= footer_at:
        raise BagCorruptError(f"{str(path)!r}: corrupt footer (summary offset {start})")
    if footer.summary_crc:
        crc = zlib.crc32(bytes(buf[start : footer_at + _PREFIX + 16]))
        if crc != footer.summary_crc:
            raise BagCorruptError(
                f"{str(path)!r}: corrupt summary section (CRC mismatch, bytes {start}.."
                f"{footer_at}); `drillstring-sim bag repair` rebuilds it from the chunks"
            )
    summary = Summary()
    pos = start
    try:
        while pos < footer_at:
            opcode, length, body = _record_at(buf, pos, footer_at)
            record = _parse_body(opcode, body)
            if isinstance(record, Schema):
                summary.schemas[record.id] = record
            elif isinstance(record, Channel):
                summary.channels[record.id] = record
            elif isinstance(record, ChunkIndex):
                summary.chunk_indexes.append(record)
            elif isinstance(record, Statistics):
                summary.statistics = record
            elif isinstance(record, MetadataIndex):
                summary.metadata_indexes.append(record)
            elif isinstance(record, AttachmentIndex):
                summary.attachment_indexes.append(record)
            pos += _PREFIX + length
    except _Bad as exc:
        raise BagCorruptError(f"{str(path)!r}: corrupt summary section ({exc})") from None
    summary.chunk_indexes.sort(key=lambda c: c.chunk_start_offset)
    return Finished(summary=summary, data_end=start, footer_at=footer_at)


def _time_text(t_ns: int, origin_ns: int) -> str:
    return f"{(t_ns - origin_ns) / 1e9:.3f} s"


def describe_chunk(
    number: int, total: int, offset: int, start_ns: int, end_ns: int, origin_ns: int
) -> str:
    """'chunk 3 of 12 (byte 12345, log time 2.000 s .. 2.990 s after the bag start, ...)'."""
    when = _dt.datetime.fromtimestamp(start_ns / 1e9, tz=_dt.UTC)
    return (
        f"chunk {number} of {total} (byte {offset}, log time {_time_text(start_ns, origin_ns)}"
        f" .. {_time_text(end_ns, origin_ns)} after the bag start, from {when:%H:%M:%S.%f} UTC)"
    )


def iter_chunk_records(
    path: Path, buf: Any, finished: Finished
) -> Iterator[tuple[ChunkIndex, list[tuple[int, Any]]]]:
    """Every chunk of a finished file through its index, checked; BagCorruptError on the first
    bad one (with its number, offset and log-time range)."""
    indexes = finished.summary.chunk_indexes
    stats = finished.summary.statistics
    origin = stats.message_start_time if stats and stats.message_count else 0
    for number, ci in enumerate(indexes, 1):
        try:
            if ci.chunk_start_offset + ci.chunk_length > finished.data_end:
                raise _Bad("its index points past the data section")
            chunk, length = _chunk_at(buf, ci.chunk_start_offset, finished.data_end)
            if length != ci.chunk_length or (chunk.message_start_time, chunk.message_end_time) != (
                ci.message_start_time,
                ci.message_end_time,
            ):
                raise _Bad("chunk header disagrees with its index")
            records = decode_chunk(chunk)
        except _Bad as exc:
            where = describe_chunk(
                number,
                len(indexes),
                ci.chunk_start_offset,
                ci.message_start_time,
                ci.message_end_time,
                origin,
            )
            raise BagCorruptError(
                f"{str(path)!r}: corrupt {where}: {exc}; `drillstring-sim bag repair` "
                "recovers the other chunks"
            ) from None
        yield ci, records


def iter_loose_messages(path: Path, buf: Any, finished: Finished) -> Iterator[Message]:
    """Messages written outside chunks (none in chunked files); checked record by record."""
    if finished.summary.chunk_indexes:
        return
    pos = len(MAGIC)
    try:
        while pos < finished.data_end:
            opcode, length, body = _record_at(buf, pos, finished.data_end)
            if opcode == Opcode.MESSAGE:
                yield _parse_body(opcode, body)
            elif opcode == Opcode.DATA_END:
                return
            pos += _PREFIX + length
    except _Bad as exc:
        raise BagCorruptError(f"{str(path)!r}: corrupt data section ({exc})") from None


# -- whole-file check ------------------------------------------------------------------------


@dataclass
class FileCheck:
    """What :func:`check_file` found in one MCAP file."""

    path: Path
    finished: bool = False
    chunks: int = 0
    chunks_bad: int = 0
    messages: int = 0
    channel_counts: dict[int, int] = field(default_factory=dict)
    topics: dict[int, str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """No problem found."""
        return not self.problems


def check_file(path: Path) -> FileCheck:
    """Verify one MCAP file whole; every problem found is listed (nothing raises)."""
    report = FileCheck(path=path)
    try:
        with mapped(path) as buf:
            _check(path, buf, report)
    except BagReadError as exc:
        report.problems.append(str(exc))
    return report


def _check(path: Path, buf: Any, report: FileCheck) -> None:
    try:
        fin = read_finished(path, buf)
    except BagReadError as exc:
        report.problems.append(str(exc))
        return
    report.finished = True
    summary = fin.summary
    report.topics = {cid: c.topic for cid, c in summary.channels.items()}
    # 1. the data section is a clean sequence of records; its chunks are the indexed ones
    indexed = {ci.chunk_start_offset for ci in summary.chunk_indexes}
    seen_chunks: set[int] = set()
    pos = len(MAGIC)
    try:
        first = True
        while pos < fin.data_end:
            opcode, length, body = _record_at(buf, pos, fin.data_end)
            if first and opcode != Opcode.HEADER:
                raise _Bad("the file does not begin with a header record")
            first = False
            if opcode == Opcode.CHUNK:
                seen_chunks.add(pos)
            elif opcode != Opcode.MESSAGE_INDEX:  # message indexes are checked per chunk
                _parse_body(opcode, body)
            pos += _PREFIX + length
            if opcode == Opcode.DATA_END:
                break
    except _Bad as exc:
        report.problems.append(f"data section damaged at byte {pos}: {exc}")
    if seen_chunks != indexed:
        report.problems.append(
            f"{len(indexed - seen_chunks)} indexed chunk(s) not found in the data section, "
            f"{len(seen_chunks - indexed)} chunk(s) not in the index"
        )
    # 2. every chunk: CRC, content, message indexes
    stats = summary.statistics
    origin = stats.message_start_time if stats and stats.message_count else 0
    counts: dict[int, int] = {}
    total = len(summary.chunk_indexes)
    for number, ci in enumerate(summary.chunk_indexes, 1):
        report.chunks += 1
        where = describe_chunk(
            number,
            total,
            ci.chunk_start_offset,
            ci.message_start_time,
            ci.message_end_time,
            origin,
        )
        try:
            chunk, length = _chunk_at(buf, ci.chunk_start_offset, fin.data_end)
            if length != ci.chunk_length:
                raise _Bad("chunk length disagrees with its index")
            records = decode_chunk(chunk)
        except _Bad as exc:
            report.chunks_bad += 1
            report.problems.append(f"corrupt {where}: {exc}")
            continue
        by_offset: dict[int, Message] = {}
        for offset, rec in records:
            if isinstance(rec, Message):
                counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                by_offset[offset] = rec
                if not ci.message_start_time <= rec.log_time <= ci.message_end_time:
                    report.problems.append(f"{where}: message log time outside its range")
        indexed_count = 0
        for cid, mi_offset in ci.message_index_offsets.items():
            try:
                opcode, _, body = _record_at(buf, mi_offset, fin.data_end)
                mi = _parse_body(opcode, body)
                if not isinstance(mi, MessageIndex) or mi.channel_id != cid:
                    raise _Bad("no message index of this channel at its offset")
                for t, off in mi.records:
                    msg = by_offset.get(off)
                    if msg is None or msg.log_time != t or msg.channel_id != cid:
                        raise _Bad("an entry does not point at its message")
                indexed_count += len(mi.records)
            except _Bad as exc:
                report.problems.append(f"{where}: message index of channel {cid}: {exc}")
        if ci.message_index_offsets and indexed_count != len(by_offset):
            report.problems.append(
                f"{where}: message indexes list {indexed_count} of {len(by_offset)} messages"
            )
    for msg in iter_loose_messages(path, buf, fin) if not summary.chunk_indexes else ():
        counts[msg.channel_id] = counts.get(msg.channel_id, 0) + 1
    report.channel_counts = counts
    report.messages = sum(counts.values())
    # 3. statistics agree with the content (only meaningful when every chunk was readable)
    if stats is not None and not report.chunks_bad:
        if stats.message_count != report.messages:
            report.problems.append(
                f"statistics count {stats.message_count} messages, the chunks hold "
                f"{report.messages}"
            )
        for cid, n in stats.channel_message_counts.items():
            if counts.get(cid, 0) != n:
                topic = report.topics.get(cid, f"channel {cid}")
                report.problems.append(
                    f"statistics count {n} messages on {topic}, the chunks hold "
                    f"{counts.get(cid, 0)}"
                )
        if stats.chunk_count != report.chunks:
            report.problems.append(
                f"statistics count {stats.chunk_count} chunks, the index lists {report.chunks}"
            )


# -- front-to-back scan (repair) -------------------------------------------------------------


@dataclass
class BadSpan:
    """Bytes that could not be used: a bad chunk or damaged records."""

    offset: int
    end: int
    reason: str
    start_ns: int | None = None
    end_ns: int | None = None


@dataclass
class GoodChunk:
    """A chunk whose CRC checks, with its records and the message indexes that follow it."""

    offset: int
    length: int
    chunk: Chunk
    records: list[tuple[int, Any]]
    message_index_offsets: dict[int, int] = field(default_factory=dict)
    message_index_length: int = 0
    indexed_messages: int = 0

    @property
    def message_count(self) -> int:
        """Messages in the chunk."""
        return sum(isinstance(rec, Message) for _, rec in self.records)


@dataclass
class Scan:
    """Everything usable in a file, read front to back."""

    size: int
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[GoodChunk] = field(default_factory=list)
    loose_messages: list[Message] = field(default_factory=list)
    metadata: list[tuple[int, int, Metadata]] = field(default_factory=list)
    bad: list[BadSpan] = field(default_factory=list)
    torn_at: int | None = None  # offset where the usable data ends (a torn tail), if any
    torn_reason: str = ""
    data_end_at: int | None = None  # offset of the DataEnd record, if reached
    clean_end: int = 0  # end of the last good record (before any bad span or tear)

    @property
    def messages(self) -> Iterator[Message]:
        """Every recovered message, in file order."""
        for c in self.chunks:
            for _, rec in c.records:
                if isinstance(rec, Message):
                    yield rec
        yield from self.loose_messages

    @property
    def pure_truncation(self) -> bool:
        """Nothing bad before the tear: the file can be finished in place."""
        return not self.bad and not self.loose_messages


def _resync(buf: Any, pos: int, end: int) -> int | None:
    """Offset of the next chunk at or after ``pos`` that decodes and checks, or None."""
    while True:
        p = buf.find(bytes([Opcode.CHUNK]), pos, end)
        if p < 0:
            return None
        try:
            chunk, _ = _chunk_at(buf, p, end)
            decode_chunk(chunk)
            return p
        except _Bad:
            pos = p + 1


def scan(buf: Any) -> Scan:
    """Read a (possibly unfinished or damaged) file front to back; see the module docstring."""
    end = len(buf)
    result = Scan(size=end)
    if not has_magic(buf):
        result.torn_at = 0
        result.torn_reason = "no MCAP magic"
        return result
    pos = len(MAGIC)
    result.clean_end = pos
    last_chunk: GoodChunk | None = None
    while pos < end:
        try:
            opcode, length, body = _record_at(buf, pos, end)
            rec_end = pos + _PREFIX + length
            if opcode == Opcode.CHUNK:
                chunk = _parse_body(opcode, body)
                try:
                    records = decode_chunk(chunk)
                except _Bad as exc:  # the length is trustworthy: skip just this chunk
                    result.bad.append(
                        BadSpan(
                            pos, rec_end, str(exc), chunk.message_start_time, chunk.message_end_time
                        )
                    )
                    last_chunk = None
                    pos = rec_end
                    continue
                last_chunk = GoodChunk(pos, rec_end - pos, chunk, records)
                result.chunks.append(last_chunk)
                for _, rec in records:
                    _take_definition(result, rec)
            elif opcode == Opcode.MESSAGE_INDEX:
                mi = _parse_body(opcode, body)
                if last_chunk is not None:
                    last_chunk.message_index_offsets[mi.channel_id] = pos
                    last_chunk.indexed_messages += len(mi.records)
                    last_chunk.message_index_length = rec_end - (
                        last_chunk.offset + last_chunk.length
                    )
            elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
                result.data_end_at = pos
                result.clean_end = pos if not result.bad else result.clean_end
                return result
            else:
                if opcode not in _KNOWN_OPCODES or opcode in (
                    Opcode.CHUNK_INDEX,
                    Opcode.STATISTICS,
                    Opcode.SUMMARY_OFFSET,
                ):
                    raise _Bad(f"unexpected record opcode 0x{opcode:02x} in the data section")
                rec = _parse_body(opcode, body)
                if isinstance(rec, Message):
                    result.loose_messages.append(rec)
                elif isinstance(rec, Metadata):
                    result.metadata.append((pos, rec_end - pos, rec))
                else:
                    _take_definition(result, rec)
                last_chunk = None  # message indexes follow their chunk directly
            pos = rec_end
            if not result.bad:
                result.clean_end = pos
        except _Bad as exc:
            nxt = _resync(buf, pos + 1, end)
            if nxt is None:
                result.torn_at = pos
                result.torn_reason = str(exc)
                return result
            result.bad.append(BadSpan(pos, nxt, str(exc)))
            last_chunk = None
            pos = nxt
    return result


def _take_definition(result: Scan, rec: Any) -> None:
    if isinstance(rec, Schema):
        result.schemas[rec.id] = rec
    elif isinstance(rec, Channel):
        result.channels[rec.id] = rec


__all__ = [
    "DECODE_ERRORS",
    "MAGIC",
    "BadSpan",
    "FileCheck",
    "Finished",
    "GoodChunk",
    "Scan",
    "check_file",
    "decode_chunk",
    "describe_chunk",
    "has_magic",
    "iter_chunk_records",
    "iter_loose_messages",
    "mapped",
    "read_finished",
    "scan",
]

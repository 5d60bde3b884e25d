"""Recover a bag whose writer died (SIGKILL, power loss) before writing its footer.

Such a file has the MCAP magic, the header and every chunk closed before the kill, then possibly a
torn record, and no summary, footer or ``metadata.yaml``: seeking readers (rosbag2, rosbags,
``mcap``'s reader) reject it. :func:`repair_bag` reads it front to back with ``mcap``'s
``StreamReader``, keeps every chunk whose CRC checks, moves the original aside as
``<file>.broken`` and writes a complete MCAP file and ``metadata.yaml`` in its place.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from .errors import BagReadError, BagRepairError
from .reader import read_summary
from .writer import (
    METADATA_FILENAME,
    BagWriter,
    bag_metadata,
    parse_qos_yaml,
    write_metadata_file,
)

try:  # the decompressors mcap uses; their errors mean a torn chunk
    from zstandard import ZstdError as _ZstdError
except ImportError:  # pragma: no cover - zstandard is a dependency of mcap here
    _ZstdError = ValueError

# Anything a truncated or torn tail can raise while decoding records.
_TRUNCATION_ERRORS = (
    McapError,
    struct.error,
    ValueError,
    RuntimeError,
    EOFError,
    zlib.error,
    _ZstdError,
    UnicodeDecodeError,
)

BROKEN_SUFFIX = ".broken"


@dataclass
class RepairReport:
    """What :func:`repair_bag` found and did."""

    folder: Path
    mcap_path: Path
    backup_path: Path | None
    already_valid: bool
    metadata_written: bool
    messages_per_topic: dict[str, int] = field(default_factory=dict)
    chunks_recovered: int = 0
    first_ns: int | None = None
    last_ns: int | None = None
    stop_reason: str = ""

    @property
    def message_count(self) -> int:
        """Messages in the repaired (or already valid) bag."""
        return sum(self.messages_per_topic.values())

    def format(self) -> str:
        """Human-readable report for the command line."""
        if self.already_valid:
            head = f"{self.mcap_path}: already a finished MCAP file"
            head += "; wrote metadata.yaml" if self.metadata_written else "; nothing to do"
        else:
            head = (
                f"{self.mcap_path}: recovered {self.message_count} messages in "
                f"{self.chunks_recovered} chunks (original kept as {self.backup_path})"
            )
        lines = [head]
        if self.first_ns is not None and self.last_ns is not None:
            lines.append(f"log time {self.first_ns / 1e9:.3f} s .. {self.last_ns / 1e9:.3f} s")
        if self.stop_reason:
            lines.append(f"stopped reading at: {self.stop_reason}")
        for topic, count in self.messages_per_topic.items():
            lines.append(f"  {topic}: {count}")
        return "\n".join(lines)


@dataclass
class _Recovered:
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    chunks: int = 0
    stop_reason: str = ""


def _find_mcap(path: Path) -> tuple[Path, Path]:
    """(folder, mcap path) of a bag given as a folder or as its .mcap file."""
    if path.is_file():
        if path.name.endswith(BROKEN_SUFFIX):
            return path.parent, path.with_name(path.name[: -len(BROKEN_SUFFIX)])
        return path.parent, path
    if not path.is_dir():
        raise BagRepairError(f"bag {str(path)!r} does not exist")
    candidates = sorted(path.glob("*.mcap"))
    if not candidates:
        broken = sorted(path.glob(f"*.mcap{BROKEN_SUFFIX}"))
        if broken:
            b = broken[0]
            return path, b.with_name(b.name[: -len(BROKEN_SUFFIX)])
        raise BagRepairError(f"bag folder {str(path)!r} holds no .mcap file")
    if len(candidates) > 1:
        names = [c.name for c in candidates]
        raise BagRepairError(f"bag folder {str(path)!r} holds several .mcap files {names}")
    return path, candidates[0]


def _scan(source: Path) -> _Recovered:
    """Every record of complete, CRC-valid chunks, in file order, up to the first torn one."""
    rec = _Recovered()
    with source.open("rb") as stream:
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=False)
        records = reader.records
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except _TRUNCATION_ERRORS as exc:
                rec.stop_reason = f"{type(exc).__name__} {exc}".strip()
                break
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except _TRUNCATION_ERRORS as exc:
                    rec.stop_reason = f"torn chunk ({type(exc).__name__} {exc})".strip()
                    break
                rec.chunks += 1
                for item in inner:
                    _take(rec, item)
            else:
                _take(rec, record)
    return rec


def _take(rec: _Recovered, record: object) -> None:
    if isinstance(record, Schema):
        rec.schemas[record.id] = record
    elif isinstance(record, Channel):
        rec.channels[record.id] = record
    elif isinstance(record, Message):
        rec.messages.append(record)
    # the "rosbag2" metadata record is rewritten from the recovered content; indexes are rebuilt.


def _metadata_from_summary(folder: Path, mcap_path: Path) -> tuple[bool, dict[str, int]]:
    """Write metadata.yaml for a finished MCAP file that lacks one."""
    summary = read_summary(mcap_path)
    stats = summary.statistics
    per_channel = dict(stats.channel_message_counts) if stats else {}
    topics = []
    counts: dict[str, int] = {}
    for cid, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        qos_text = channel.metadata.get("offered_qos_profiles", "")
        topics.append(
            {
                "name": channel.topic,
                "type": schema.name if schema else "",
                "qos_profiles": parse_qos_yaml(qos_text, channel.topic) if qos_text else [],
                "type_hash": channel.metadata.get("topic_type_hash", ""),
                "message_count": per_channel.get(cid, 0),
            }
        )
        counts[channel.topic] = per_channel.get(cid, 0)
    info = bag_metadata(
        relative_file=mcap_path.name,
        topics=topics,
        start_ns=stats.message_start_time if stats else 0,
        end_ns=stats.message_end_time if stats else 0,
        message_count=stats.message_count if stats else 0,
    )
    write_metadata_file(folder, info)
    return True, counts


def repair_bag(path: Path | str) -> RepairReport:
    """Make a bag whose writer was killed readable again; see the module docstring.

    ``path`` is the bag folder (or its .mcap file). A bag that is already finished is left as
    it is (only a missing ``metadata.yaml`` is written). Raises :class:`BagRepairError` when
    nothing can be recovered.
    """
    folder, mcap_path = _find_mcap(Path(path))
    backup = mcap_path.with_name(mcap_path.name + BROKEN_SUFFIX)
    meta_path = folder / METADATA_FILENAME

    if mcap_path.is_file():
        try:
            read_summary(mcap_path)
            finished = True
        except BagReadError:
            finished = False
        if finished:
            written = False
            if not meta_path.is_file():
                written, counts = _metadata_from_summary(folder, mcap_path)
            else:
                counts = _counts_of(mcap_path)
            return RepairReport(
                folder=folder,
                mcap_path=mcap_path,
                backup_path=None,
                already_valid=True,
                metadata_written=written,
                messages_per_topic=counts,
            )
        if backup.exists():
            raise BagRepairError(
                f"both {mcap_path.name} (unfinished) and {backup.name} exist in {str(folder)!r}: "
                "move one away first"
            )
        mcap_path.replace(backup)
    elif not backup.is_file():
        raise BagRepairError(f"no {mcap_path.name} or {backup.name} in {str(folder)!r}")
    # else: an earlier repair moved the file aside and died before writing the new one

    if meta_path.is_file():
        meta_path.replace(meta_path.with_name(METADATA_FILENAME + BROKEN_SUFFIX))

    rec = _scan(backup)
    if not rec.channels:
        raise BagRepairError(
            f"{str(backup)!r}: no complete chunk with channel definitions could be recovered"
            + (f" ({rec.stop_reason})" if rec.stop_reason else "")
        )

    stem = mcap_path.name[: -len("_0.mcap")] if mcap_path.name.endswith("_0.mcap") else None
    if stem is None:
        raise BagRepairError(
            f"{mcap_path.name!r} is not named <name>_0.mcap as rosbag2 names its files"
        )
    counts: dict[str, int] = {}
    with BagWriter(folder, storage_name=stem) as writer:
        for channel in sorted(rec.channels.values(), key=lambda c: c.id):
            schema = rec.schemas.get(channel.schema_id)
            if schema is None:
                continue
            writer.add_topic(
                channel.topic,
                schema.name,
                channel.metadata.get("offered_qos_profiles") or None,
                schema_text=schema.data.decode("utf-8"),
                type_hash=channel.metadata.get("topic_type_hash", ""),
            )
            counts[channel.topic] = 0
        for message in rec.messages:
            channel = rec.channels.get(message.channel_id)
            if channel is None or channel.topic not in counts:
                continue
            writer.write(
                channel.topic, message.log_time, message.data, publish_time_ns=message.publish_time
            )
            counts[channel.topic] += 1
    times = [m.log_time for m in rec.messages]
    return RepairReport(
        folder=folder,
        mcap_path=mcap_path,
        backup_path=backup,
        already_valid=False,
        metadata_written=True,
        messages_per_topic=counts,
        chunks_recovered=rec.chunks,
        first_ns=min(times) if times else None,
        last_ns=max(times) if times else None,
        stop_reason=rec.stop_reason,
    )


def _counts_of(mcap_path: Path) -> dict[str, int]:
    summary = read_summary(mcap_path)
    per_channel = dict(summary.statistics.channel_message_counts) if summary.statistics else {}
    return {c.topic: per_channel.get(cid, 0) for cid, c in summary.channels.items()}


__all__ = ["RepairReport", "repair_bag"]

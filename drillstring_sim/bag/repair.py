"""Recover a bag that is unfinished (writer killed, disk full) or damaged (bad chunks).

:func:`repair_bag` first checks that it was given a bag folder, an ``.mcap`` or an
``.mcap.broken`` file that starts with the MCAP magic; anything else is refused before a file
is touched. It then reads the file front to back (:func:`.integrity.scan`): every chunk whose
CRC checks is kept, a bad chunk is skipped (and reported with its log-time range), a damaged
length is passed by searching the next valid chunk, and a torn tail ends the scan.

The repaired bag is written beside the original, in a hidden folder ``.repair-<name>`` of the
same bag folder, and swapped in only when it is complete: the original ``.mcap`` keeps its
bytes under ``<file>.broken`` (a hard link, so the swap costs no space; ``.broken.1``, ... when
that name is taken), then the new file replaces the ``.mcap`` name atomically, then the new
``metadata.yaml`` (an old one is kept as ``metadata.yaml.broken``). At every moment the folder
holds a readable ``.mcap`` or the original. A finished bag whose every check passes is left as
it is (only a missing or wrong ``metadata.yaml`` is rewritten), so repair is idempotent.

When the disk has less free space than the repaired copy needs, a bag that is only truncated
(a torn tail, nothing bad before it) is finished in place (:func:`finish_in_place`: the torn
tail is cut off and the summary, footer and ``metadata.yaml`` appended, which needs only a few
kilobytes); otherwise repair changes nothing and says how many bytes it needs.
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.records import (
    Channel,
    ChunkIndex,
    Schema,
    Statistics,
)

from .errors import BagError, BagReadError, BagRepairError
from .integrity import (
    Scan,
    check_file,
    has_magic,
    mapped,
    read_finished,
    scan,
)
from .mcapfile import MAGIC, closing_bytes
from .reader import bag_files
from .writer import (
    METADATA_FILENAME,
    RESERVE_FILENAME,
    BagWriter,
    bag_metadata,
    dump_metadata_yaml,
    parse_qos_yaml,
    write_metadata_file,
)

BROKEN_SUFFIX = ".broken"
TMP_PREFIX = ".repair-"
_BROKEN_RE = re.compile(r"^(?P<target>.+\.mcap)\.broken(\.\d+)?$")
# Summary, footer, rosbag2 metadata record and metadata.yaml of a repaired bag: a generous
# bound on top of the chunks themselves.
_OVERHEAD_BYTES = 256 * 1024
_PER_CHUNK_BYTES = 1024
_BLOCK_BYTES = 4096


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
    dropped: list[str] = field(default_factory=list)  # bad chunks / damaged spans skipped
    in_place: bool = False
    messages_lost: int | None = None  # known when the damaged file still had its statistics

    @property
    def message_count(self) -> int:
        """Messages in the repaired (or already valid) bag."""
        return sum(self.messages_per_topic.values())

    def format(self) -> str:
        """Human-readable report for the command line."""
        if self.already_valid:
            head = f"{self.mcap_path}: already a finished MCAP file, every check passed"
            head += "; wrote metadata.yaml" if self.metadata_written else "; nothing to do"
        elif self.in_place:
            head = (
                f"{self.mcap_path}: finished in place with {self.message_count} messages in "
                f"{self.chunks_recovered} chunks (too little free space for a copy; the torn "
                "tail was cut off)"
            )
        else:
            head = (
                f"{self.mcap_path}: recovered {self.message_count} messages in "
                f"{self.chunks_recovered} chunks"
                + (f" (original kept as {self.backup_path.name})" if self.backup_path else "")
            )
        lines = [head]
        if self.first_ns is not None and self.last_ns is not None:
            lines.append(f"log time {self.first_ns / 1e9:.3f} s .. {self.last_ns / 1e9:.3f} s")
        for item in self.dropped:
            lines.append(f"dropped: {item}")
        if self.messages_lost:
            lines.append(f"messages lost in dropped chunks: {self.messages_lost}")
        if self.stop_reason:
            lines.append(f"stopped reading at: {self.stop_reason}")
        for topic, count in self.messages_per_topic.items():
            lines.append(f"  {topic}: {count}")
        return "\n".join(lines)


# -- what to repair ----------------------------------------------------------------------------


def _magic_ok(path: Path) -> bool:
    try:
        with path.open("rb") as f:
            return has_magic(f.read(len(MAGIC)))
    except OSError:
        return False


def _brokens_of(target: Path) -> list[Path]:
    """Backups ``<target>.broken[.N]`` of a target, newest first."""
    found = [
        p
        for p in target.parent.glob(target.name + BROKEN_SUFFIX + "*")
        if _BROKEN_RE.match(p.name) and p.is_file()
    ]
    return sorted(found, key=lambda p: p.stat().st_mtime, reverse=True)


def _resolve(path: Path) -> tuple[Path, Path, Path]:
    """(folder, target .mcap path, source file to read); nothing is touched."""
    if path.is_file():
        if path.name.endswith(".mcap"):
            target = source = path
        else:
            m = _BROKEN_RE.match(path.name)
            if m is None:
                raise BagRepairError(
                    f"{str(path)!r} is not a bag: give a bag folder, a .mcap or a .mcap.broken "
                    "file (nothing was changed)"
                )
            target, source = path.with_name(m.group("target")), path
        if not _magic_ok(source):
            raise BagRepairError(
                f"{str(source)!r} is not an MCAP file (no MCAP magic at its start); nothing was "
                "changed"
            )
        return path.parent, target, source
    if not path.is_dir():
        raise BagRepairError(f"bag {str(path)!r} does not exist")
    mcaps = sorted(p for p in path.glob("*.mcap") if p.is_file())
    if len(mcaps) > 1:
        names = [c.name for c in mcaps]
        raise BagRepairError(f"bag folder {str(path)!r} holds several .mcap files {names}")
    if mcaps:
        target = mcaps[0]
        if _magic_ok(target):
            return path, target, target
        brokens = _brokens_of(target)
        if not brokens:
            raise BagRepairError(
                f"{str(target)!r} is not an MCAP file (no MCAP magic) and there is no "
                f"{target.name}{BROKEN_SUFFIX} to recover from"
            )
        return path, target, brokens[0]
    brokens = sorted(
        (p for p in path.glob(f"*.mcap{BROKEN_SUFFIX}*") if _BROKEN_RE.match(p.name)),
        key=lambda p: p.stat().st_mtime,
        reverse=True,
    )
    if not brokens:
        raise BagRepairError(f"bag folder {str(path)!r} holds no .mcap file")
    m = _BROKEN_RE.match(brokens[0].name)
    assert m is not None
    return path, path / m.group("target"), brokens[0]


def _storage_stem(target: Path) -> str:
    if not target.name.endswith("_0.mcap") or len(target.name) <= len("_0.mcap"):
        raise BagRepairError(
            f"{target.name!r} is not named <name>_0.mcap as rosbag2 names its files "
            "(nothing was changed)"
        )
    return target.name[: -len("_0.mcap")]


def _unique(path: Path) -> Path:
    if not path.exists():
        return path
    n = 1
    while path.with_name(f"{path.name}.{n}").exists():
        n += 1
    return path.with_name(f"{path.name}.{n}")


def _remove_leftovers(folder: Path) -> None:
    """A crashed repair's temporary folder and a killed recorder's space reserve."""
    for tmp in folder.glob(TMP_PREFIX + "*"):
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
    reserve = folder / RESERVE_FILENAME
    if reserve.is_file():
        reserve.unlink(missing_ok=True)


# -- metadata ----------------------------------------------------------------------------------


def _rosbag2_info(
    relative_file: str,
    schemas: dict[int, Schema],
    channels: dict[int, Channel],
    counts: dict[int, int],
    start_ns: int,
    end_ns: int,
) -> dict[str, Any]:
    topics = []
    for cid, channel in sorted(channels.items()):
        schema = schemas.get(channel.schema_id)
        qos_text = channel.metadata.get("offered_qos_profiles", "")
        try:
            profiles = parse_qos_yaml(qos_text, channel.topic) if qos_text else []
        except BagError:  # a damaged QoS text must not stop a repair
            profiles = []
        topics.append(
            {
                "name": channel.topic,
                "type": schema.name if schema else "",
                "qos_profiles": profiles,
                "type_hash": channel.metadata.get("topic_type_hash", ""),
                "message_count": counts.get(cid, 0),
            }
        )
    return bag_metadata(
        relative_file=relative_file,
        topics=topics,
        start_ns=start_ns,
        end_ns=end_ns,
        message_count=sum(counts.values()),
    )


def _metadata_matches(folder: Path, target: Path, info: dict[str, Any]) -> bool:
    try:
        _, meta = bag_files(folder)
    except BagReadError:
        return False
    if meta is None:
        return False
    return (
        meta.get("relative_file_paths") == [target.name]
        and meta.get("message_count") == info["message_count"]
        and [
            (t.get("topic_metadata", {}).get("name"), t.get("message_count"))
            for t in meta.get("topics_with_message_count") or []
        ]
        == [
            (t["topic_metadata"]["name"], t["message_count"])
            for t in info["topics_with_message_count"]
        ]
    )


def _counts_by_topic(channels: dict[int, Channel], counts: dict[int, int]) -> dict[str, int]:
    out: dict[str, int] = {}
    for cid, channel in sorted(channels.items()):
        out[channel.topic] = out.get(channel.topic, 0) + counts.get(cid, 0)
    return out


# -- finishing in place ------------------------------------------------------------------------


def _tail_bytes(start: int, sc: Scan, info: dict[str, Any], counts: dict[int, int]) -> bytes:
    """rosbag2 metadata record, DataEnd, summary, footer and magic for a file cut at ``start``."""
    times = [m.log_time for m in sc.messages]
    stats = Statistics(
        message_count=len(times),
        schema_count=len(sc.schemas),
        channel_count=len(sc.channels),
        attachment_count=0,
        metadata_count=1,
        chunk_count=len(sc.chunks),
        message_start_time=min(times) if times else 0,
        message_end_time=max(times) if times else 0,
        channel_message_counts=dict(counts),
    )
    indexes = []
    for c in sc.chunks:
        complete = c.indexed_messages == c.message_count
        indexes.append(
            ChunkIndex(
                message_start_time=c.chunk.message_start_time,
                message_end_time=c.chunk.message_end_time,
                chunk_start_offset=c.offset,
                chunk_length=c.length,
                message_index_offsets=dict(c.message_index_offsets) if complete else {},
                message_index_length=c.message_index_length if complete else 0,
                compression=c.chunk.compression,
                compressed_size=len(c.chunk.data),
                uncompressed_size=c.chunk.uncompressed_size,
            )
        )
    return closing_bytes(
        start,
        schemas=sc.schemas.values(),
        channels=sc.channels.values(),
        statistics=stats,
        chunk_indexes=indexes,
        rosbag2_metadata_yaml=yaml.safe_dump(info, sort_keys=False),
    )


def finish_in_place(mcap_path: Path | str, pending: bytes = b"") -> RepairReport:
    """Finish an unfinished MCAP file where it lies: cut the torn tail, append the summary.

    Only for a file that is merely truncated (every record before the tear is good); needs a
    few kilobytes of free space (less than the torn tail usually frees). ``pending`` are
    complete chunk records a writer could not write (:meth:`BagWriter.abort`): they are
    appended after the cut when the space allows. Writes ``metadata.yaml`` beside it. Raises
    :class:`BagRepairError` otherwise.
    """
    path = Path(mcap_path)
    folder = path.parent
    try:
        with mapped(path) as buf:
            sc = scan(buf)
        before_pending = sc.clean_end if pending and sc.pure_truncation else None
        if before_pending is not None:
            try:
                with path.open("r+b") as f:
                    f.truncate(before_pending)
                    f.seek(before_pending)
                    f.write(pending)
                    f.flush()
            except OSError:  # no room for them: back to the clean cut
                with path.open("r+b") as f:
                    f.truncate(before_pending)
                before_pending = None
            with mapped(path) as buf:
                sc = scan(buf)
    except BagReadError as exc:
        raise BagRepairError(str(exc)) from exc
    cut, info, counts, tail, needed, available = _finish_plan(path, sc)
    if before_pending is not None and available < needed:
        # the pending records fit, but then the summary does not: without them it may (a bag
        # that holds every record written before the error beats an unfinished one)
        with path.open("r+b") as f:
            f.truncate(before_pending)
        with mapped(path) as buf:
            sc = scan(buf)
        cut, info, counts, tail, needed, available = _finish_plan(path, sc)
    times = [m.log_time for m in sc.messages]
    if available < needed:
        raise BagRepairError(
            f"finishing {str(path)!r} in place needs about {needed} bytes free, "
            f"{shutil.disk_usage(folder).free} are available: free some space and run it again "
            "(nothing was changed)"
        )
    try:
        with path.open("r+b") as f:
            f.truncate(cut)  # frees the torn tail before anything is written
            f.seek(cut)
            f.write(tail)
            f.flush()
            os.fsync(f.fileno())
        write_metadata_file(folder, info)
    except OSError as exc:
        with path.open("r+b") as f:  # back to a clean truncated file, repairable later
            f.truncate(cut)
        raise BagRepairError(
            f"finishing {str(path)!r} in place failed ({exc.strerror or exc}); it needs about "
            f"{needed} bytes free: free some space and run `drillstring-sim bag repair` again"
        ) from exc
    return RepairReport(
        folder=folder,
        mcap_path=path,
        backup_path=None,
        already_valid=False,
        metadata_written=True,
        messages_per_topic=_counts_by_topic(sc.channels, counts),
        chunks_recovered=len(sc.chunks),
        first_ns=min(times) if times else None,
        last_ns=max(times) if times else None,
        stop_reason=sc.torn_reason,
        in_place=True,
    )


def _finish_plan(
    path: Path, sc: Any
) -> tuple[int, dict[str, Any], dict[int, int], bytes, int, int]:
    """(cut, rosbag2 info, messages per channel, summary tail, bytes needed, bytes available)
    for finishing the scanned file ``sc`` at ``path`` in place; raises BagRepairError where it
    cannot be."""
    if not sc.pure_truncation:
        raise BagRepairError(
            f"{str(path)!r} has damaged chunks before its end: it cannot be finished in place"
        )
    if not sc.channels:
        raise BagRepairError(f"{str(path)!r}: no channel definitions could be recovered")
    cut = sc.clean_end
    if sc.chunks:  # a rosbag2 metadata record written by a close that failed later is redone
        last_chunk_end = sc.chunks[-1].offset + sc.chunks[-1].length
        for off, _, meta in sc.metadata:
            if meta.name == "rosbag2" and off >= last_chunk_end:
                cut = min(cut, off)
    counts: dict[int, int] = {}
    for msg in sc.messages:
        counts[msg.channel_id] = counts.get(msg.channel_id, 0) + 1
    times = [m.log_time for m in sc.messages]
    info = _rosbag2_info(
        path.name, sc.schemas, sc.channels, counts, min(times, default=0), max(times, default=0)
    )
    tail = _tail_bytes(cut, sc, info, counts)
    meta_bytes = len(dump_metadata_yaml(info).encode("utf-8"))
    needed = len(tail) + meta_bytes + 2 * _BLOCK_BYTES
    available = (
        shutil.disk_usage(path.parent).free + max(0, sc.size - cut) // _BLOCK_BYTES * _BLOCK_BYTES
    )
    return cut, info, counts, tail, needed, available


# -- repair ------------------------------------------------------------------------------------


def _already_valid(folder: Path, target: Path) -> RepairReport | None:
    """The report for a finished bag that passes every check (metadata.yaml made right)."""
    check = check_file(target)
    if not (check.finished and check.ok):
        return None
    with mapped(target) as buf:
        summary = read_finished(target, buf).summary
    stats = summary.statistics
    info = _rosbag2_info(
        target.name,
        summary.schemas,
        summary.channels,
        check.channel_counts,
        stats.message_start_time if stats else 0,
        stats.message_end_time if stats else 0,
    )
    written = False
    if not _metadata_matches(folder, target, info):
        meta = folder / METADATA_FILENAME
        if meta.is_file():
            _keep(meta)
        write_metadata_file(folder, info)
        written = True
    return RepairReport(
        folder=folder,
        mcap_path=target,
        backup_path=None,
        already_valid=True,
        metadata_written=written,
        messages_per_topic=_counts_by_topic(summary.channels, check.channel_counts),
    )


def _keep(path: Path) -> Path:
    """Keep ``path``'s bytes under a new ``.broken`` name; the original name stays (hard link)
    where the file system allows it."""
    backup = _unique(path.with_name(path.name + BROKEN_SUFFIX))
    try:
        os.link(path, backup)
    except OSError:
        shutil.copy2(path, backup)
    return backup


def _definitions(source: Path, sc: Scan) -> tuple[dict[int, Schema], dict[int, Channel], int]:
    """Schemas and channels (the scan's, completed from a readable summary) and, when the
    summary's statistics survive, the message count the file should hold (else -1)."""
    schemas, channels = dict(sc.schemas), dict(sc.channels)
    expected = -1
    try:
        with mapped(source) as buf:
            summary = read_finished(source, buf).summary
    except BagReadError:
        return schemas, channels, expected
    for sid, schema in summary.schemas.items():
        schemas.setdefault(sid, schema)
    for cid, channel in summary.channels.items():
        channels.setdefault(cid, channel)
    if summary.statistics is not None:
        expected = summary.statistics.message_count
    return schemas, channels, expected


def _needed_bytes(sc: Scan) -> int:
    data = sum(c.length for c in sc.chunks) + sum(len(m.data) + 31 for m in sc.loose_messages)
    return data + _OVERHEAD_BYTES + _PER_CHUNK_BYTES * len(sc.chunks)


def _dropped_text(sc: Scan) -> list[str]:
    times = [m.log_time for m in sc.messages]
    origin = min(times) if times else 0
    out = []
    for span in sc.bad:
        when = ""
        if span.start_ns is not None and span.end_ns is not None:
            when = (
                f", log time {(span.start_ns - origin) / 1e9:.3f} s .. "
                f"{(span.end_ns - origin) / 1e9:.3f} s after the first recovered message"
            )
        out.append(f"bytes {span.offset}..{span.end}{when}: {span.reason}")
    return out


def repair_bag(path: Path | str) -> RepairReport:
    """Make an unfinished or damaged bag readable again; see the module docstring.

    ``path`` is the bag folder, its .mcap file or an ``.mcap.broken`` backup. Raises
    :class:`BagRepairError` (one line, nothing changed) when the input is not a bag, nothing
    can be recovered or the disk lacks the space the repair needs.
    """
    folder, target, source = _resolve(Path(path))
    stem = _storage_stem(target)
    if target.is_file() and _magic_ok(target):  # idempotent, also when given the .broken
        valid = _already_valid(folder, target)
        if valid is not None:
            _remove_leftovers(folder)
            return valid
    try:
        with mapped(source) as buf:
            sc = scan(buf)
    except BagReadError as exc:
        raise BagRepairError(str(exc)) from exc
    schemas, channels, expected = _definitions(source, sc)
    sc.schemas, sc.channels = schemas, channels
    if not channels or next(iter(sc.messages), None) is None:
        raise BagRepairError(
            f"{str(source)!r}: no complete chunk with messages could be recovered"
            + (f" ({sc.torn_reason})" if sc.torn_reason else "")
            + "; nothing was changed"
        )
    _remove_leftovers(folder)
    needed = _needed_bytes(sc)
    free = shutil.disk_usage(folder).free
    in_place_ok = source == target and sc.pure_truncation
    if free < needed:
        if in_place_ok:
            return finish_in_place(target)
        raise BagRepairError(_space_message(folder, needed, free))
    tmp = folder / f"{TMP_PREFIX}{stem}"
    counts: dict[int, int] = {}
    try:
        with BagWriter(tmp, storage_name=stem) as writer:
            for cid, channel in sorted(channels.items()):
                schema = schemas.get(channel.schema_id)
                if schema is None:
                    continue
                writer.add_topic(
                    channel.topic,
                    schema.name,
                    channel.metadata.get("offered_qos_profiles") or None,
                    schema_text=schema.data.decode("utf-8", errors="replace"),
                    type_hash=channel.metadata.get("topic_type_hash", ""),
                )
                counts[cid] = 0
            for message in sc.messages:
                channel = channels.get(message.channel_id)
                if channel is None or message.channel_id not in counts:
                    continue
                writer.write(
                    channel.topic,
                    message.log_time,
                    message.data,
                    publish_time_ns=message.publish_time,
                )
                counts[message.channel_id] += 1
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if in_place_ok:
            return finish_in_place(target)
        free = shutil.disk_usage(folder).free
        raise BagRepairError(
            f"{_space_message(folder, needed, free)} ({exc.strerror or exc})"
        ) from exc
    backup = _swap(folder, tmp, target, source)
    recovered = [m for m in sc.messages if m.channel_id in counts]
    times = [m.log_time for m in recovered]
    lost = expected - len(recovered) if expected >= 0 and sc.bad else None
    return RepairReport(
        folder=folder,
        mcap_path=target,
        backup_path=backup,
        already_valid=False,
        metadata_written=True,
        messages_per_topic=_counts_by_topic(
            {c: ch for c, ch in channels.items() if c in counts}, counts
        ),
        chunks_recovered=len(sc.chunks),
        first_ns=min(times) if times else None,
        last_ns=max(times) if times else None,
        stop_reason=sc.torn_reason,
        dropped=_dropped_text(sc),
        messages_lost=lost,
    )


def _space_message(folder: Path, needed: int, free: int) -> str:
    return (
        f"repair needs about {needed} bytes ({needed / 2**20:.1f} MiB) free in {str(folder)!r}, "
        f"{free} bytes are available: free some space and run it again (nothing was changed)"
    )


def _swap(folder: Path, tmp: Path, target: Path, source: Path) -> Path | None:
    """Put the repaired files of ``tmp`` in place; returns where the original bytes are kept."""
    backup: Path | None = None
    if target.exists():
        if source == target:
            backup = _keep(target)  # same bytes, second name; target still readable
        else:  # an unreadable leftover (e.g. empty) beside the .broken source: keep it too
            backup = _unique(target.with_name(target.name + BROKEN_SUFFIX))
            os.replace(target, backup)
            backup = source
    else:
        backup = source if source != target else None
    os.replace(tmp / target.name, target)
    meta = folder / METADATA_FILENAME
    if meta.is_file():
        _keep(meta)
    os.replace(tmp / METADATA_FILENAME, meta)
    shutil.rmtree(tmp, ignore_errors=True)
    return backup


__all__ = ["BROKEN_SUFFIX", "RepairReport", "finish_in_place", "repair_bag"]

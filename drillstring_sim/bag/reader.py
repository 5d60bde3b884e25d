"""Read rosbag2-layout MCAP bags into numpy time series.

:func:`read_bag` deserialises every message with rclpy (the message classes of the installed ROS
packages); :func:`read_float64` decodes ``std_msgs/msg/Float64`` topics straight from their CDR
bytes, which is about a hundred times faster for long records. :func:`bag_info` gives what
``ros2 bag info`` prints.
"""

from __future__ import annotations

import datetime as _dt
import itertools
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from mcap.records import Channel, Message, Schema
from mcap.summary import Summary

from . import msgdefs
from .errors import BagReadError
from .integrity import check_file, iter_chunk_records, iter_loose_messages, mapped, read_finished
from .writer import METADATA_FILENAME

FLOAT64_TYPE = "std_msgs/msg/Float64"
# CDR encapsulation headers: plain CDR big / little endian (XCDR1), as rmw_fastrtps writes.
_CDR_BE = b"\x00\x00"
_CDR_LE = b"\x00\x01"


@dataclass
class TopicSeries:
    """All messages of one topic: log times (ns, int64), type and deserialised messages."""

    topic: str
    msg_type: str
    t_ns: np.ndarray
    messages: list[Any] = field(default_factory=list)
    #: a std_msgs/Float64 topic read with ``float64_arrays``: its values, no message objects
    data: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t_ns.size)

    @property
    def t_s(self) -> np.ndarray:
        """Log times in seconds (float64)."""
        return self.t_ns.astype(np.float64) * 1e-9

    def values(self, attr: str = "data") -> np.ndarray:
        """One attribute of every message as a numpy array (``data`` of std_msgs scalars)."""
        try:
            return np.asarray([getattr(m, attr) for m in self.messages])
        except AttributeError:
            raise BagReadError(
                f"topic {self.topic!r} ({self.msg_type}) messages have no field {attr!r}"
            ) from None


@dataclass
class TopicInfo:
    """One topic of a bag as ``ros2 bag info`` lists it."""

    name: str
    msg_type: str
    message_count: int
    serialization_format: str


@dataclass
class BagInfo:
    """Summary of a bag (from the MCAP summary section and ``metadata.yaml``)."""

    files: list[Path]
    size_bytes: int
    storage_identifier: str
    ros_distro: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: list[TopicInfo]
    has_metadata_yaml: bool

    @property
    def duration_ns(self) -> int:
        """Last minus first log time (0 for an empty bag)."""
        return max(0, self.end_ns - self.start_ns) if self.message_count else 0


def bag_files(path: Path | str) -> tuple[list[Path], dict[str, Any] | None]:
    """The MCAP files of a bag (folder or bare ``.mcap``) and its parsed metadata, if any."""
    p = Path(path)
    if p.is_file():
        if p.suffix != ".mcap":
            raise BagReadError(f"{str(p)!r} is not a .mcap file or a bag folder")
        meta_path = p.parent / METADATA_FILENAME
        return [p], _load_metadata(meta_path) if meta_path.is_file() else None
    if not p.is_dir():
        raise BagReadError(f"bag {str(p)!r} does not exist")
    meta_path = p / METADATA_FILENAME
    if meta_path.is_file():
        meta = _load_metadata(meta_path)
        rel = meta.get("relative_file_paths") or []
        files = [p / r for r in rel]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagReadError(f"bag {str(p)!r}: metadata.yaml lists missing files {missing}")
        if meta.get("storage_identifier", "mcap") != "mcap":
            raise BagReadError(
                f"bag {str(p)!r}: storage {meta.get('storage_identifier')!r} is not mcap"
            )
        return files, meta
    files = sorted(p.glob("*.mcap"))
    if not files:
        raise BagReadError(f"bag folder {str(p)!r} holds no metadata.yaml and no .mcap file")
    return files, None


def _load_metadata(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise BagReadError(f"cannot parse {str(path)!r}: {exc}") from exc
    if not isinstance(data, dict) or "rosbag2_bagfile_information" not in data:
        raise BagReadError(f"{str(path)!r} has no rosbag2_bagfile_information mapping")
    info = data["rosbag2_bagfile_information"]
    if not isinstance(info, dict):
        raise BagReadError(f"{str(path)!r}: rosbag2_bagfile_information is not a mapping")
    return info


def read_summary(mcap_path: Path) -> Summary:
    """The summary section of a finished MCAP file, its CRC checked.

    :class:`BagReadError` when the file is unfinished (no footer or summary),
    :class:`BagCorruptError` when the summary fails its CRC.
    """
    with mapped(Path(mcap_path)) as buf:
        return read_finished(Path(mcap_path), buf).summary


def _iter_raw(
    path: Path | str, topics: Collection[str] | None
) -> Iterator[tuple[Schema | None, Channel, Message]]:
    """Every message of the bag's files (in file order), each chunk checked against its CRC."""
    files, _ = bag_files(path)
    for mcap_path in files:
        with mapped(mcap_path) as buf:
            fin = read_finished(mcap_path, buf)
            schemas = dict(fin.summary.schemas)
            channels = dict(fin.summary.channels)

            for _, records in iter_chunk_records(mcap_path, buf, fin):
                for _, rec in records:
                    if isinstance(rec, Schema):
                        schemas.setdefault(rec.id, rec)
                    elif isinstance(rec, Channel):
                        channels.setdefault(rec.id, rec)
                    elif isinstance(rec, Message):
                        found = _resolve(schemas, channels, rec, topics)
                        if found is not None:
                            yield found[0], found[1], rec
            for rec in iter_loose_messages(mcap_path, buf, fin):
                found = _resolve(schemas, channels, rec, topics)
                if found is not None:
                    yield found[0], found[1], rec


def _resolve(
    schemas: dict[int, Schema],
    channels: dict[int, Channel],
    message: Message,
    topics: Collection[str] | None,
) -> tuple[Schema | None, Channel] | None:
    channel = channels.get(message.channel_id)
    if channel is None or (topics and channel.topic not in topics):
        return None
    return schemas.get(channel.schema_id), channel


def read_raw(path: Path | str) -> list[tuple[Schema | None, Channel, Message]]:
    """Every (schema, channel, message) of a bag in log-time order, chunk CRCs checked."""
    items = list(_iter_raw(path, None))
    items.sort(key=lambda item: item[2].log_time)  # stable: file order within one log time
    return items


def _collect(
    path: Path | str, topics: Collection[str] | None
) -> dict[str, tuple[str, list[int], list[bytes]]]:
    """Per topic: type, log times and raw CDR payloads, in log-time order."""
    raw: dict[str, tuple[str, list[int], list[bytes]]] = {}
    for schema, channel, message in _iter_raw(path, topics):
        entry = raw.get(channel.topic)
        if entry is None:
            msg_type = schema.name if schema is not None else ""
            entry = raw[channel.topic] = (msg_type, [], [])
        entry[1].append(message.log_time)
        entry[2].append(message.data)
    for topic, (msg_type, times, payloads) in list(raw.items()):
        if any(b < a for a, b in itertools.pairwise(times)):
            order = sorted(range(len(times)), key=times.__getitem__)
            raw[topic] = (msg_type, [times[i] for i in order], [payloads[i] for i in order])
    # topics declared but without messages appear with empty series
    files, _ = bag_files(path)
    for mcap_path in files:
        summary = read_summary(mcap_path)
        for channel in summary.channels.values():
            if topics and channel.topic not in topics:
                continue
            if channel.topic not in raw:
                schema = summary.schemas.get(channel.schema_id)
                raw[channel.topic] = (schema.name if schema else "", [], [])
    if topics:
        unknown = sorted(set(topics) - set(raw))
        if unknown:
            raise BagReadError(f"bag {str(path)!r} has no topics {unknown}")
    return raw


def topic_names(path: Path | str) -> dict[str, str]:
    """Topic name -> message type of a bag, from the MCAP summaries only (no pass over the
    messages: cheap, but no CRC check; :func:`bag_info` does that)."""
    files, _ = bag_files(path)
    names: dict[str, str] = {}
    for mcap_path in files:
        summary = read_summary(mcap_path)
        for channel in summary.channels.values():
            schema = summary.schemas.get(channel.schema_id)
            names.setdefault(channel.topic, schema.name if schema else "")
    return names


def read_payloads(
    path: Path | str, topics: Collection[str] | None = None
) -> dict[str, tuple[str, np.ndarray, list[bytes]]]:
    """Per topic: type, log times (ns, int64) and the CDR payloads, not deserialised (chunk
    CRCs checked), for a reader that deserialises only the messages it needs."""
    return {
        topic: (msgdefs.normalize_type_name(msg_type), np.asarray(times, dtype=np.int64), data)
        for topic, (msg_type, times, data) in _collect(path, topics).items()
    }


def read_bag(
    path: Path | str, topics: Collection[str] | None = None, *, float64_arrays: bool = False
) -> dict[str, TopicSeries]:
    """Read a bag (folder with metadata.yaml, or a bare .mcap) into per-topic series.

    Messages are deserialised with rclpy into the installed message classes. ``topics`` limits
    the result (an unknown name raises :class:`BagReadError`). ``float64_arrays``: the
    std_msgs/Float64 topics come back decoded straight from their CDR bytes as ``data`` (see
    :func:`read_float64`), without message objects, in the same pass over the bag.
    """
    from rclpy.serialization import deserialize_message

    result: dict[str, TopicSeries] = {}
    for topic, (msg_type, times, payloads) in _collect(path, topics).items():
        if float64_arrays and msg_type and msgdefs.normalize_type_name(msg_type) == FLOAT64_TYPE:
            result[topic] = TopicSeries(
                topic=topic,
                msg_type=FLOAT64_TYPE,
                t_ns=np.asarray(times, dtype=np.int64),
                data=decode_float64(payloads, topic),
            )
            continue
        try:
            cls = msgdefs.get_message_class(msg_type)
        except msgdefs.MessageTypeError as exc:
            raise BagReadError(f"topic {topic!r}: {exc}") from exc
        messages = [deserialize_message(data, cls) for data in payloads]
        result[topic] = TopicSeries(
            topic=topic,
            msg_type=msgdefs.normalize_type_name(msg_type),
            t_ns=np.asarray(times, dtype=np.int64),
            messages=messages,
        )
    return result


def decode_float64(payloads: list[bytes], topic: str = "?") -> np.ndarray:
    """Values of CDR-serialised ``std_msgs/msg/Float64`` messages, without rclpy.

    The CDR stream is a 4-byte encapsulation header then the float64 at offset 4 (8-aligned
    relative to the header end): 12 bytes in all.
    """
    if not payloads:
        return np.zeros(0, dtype=np.float64)
    blob = b"".join(payloads)
    if len(blob) != 12 * len(payloads) or any(len(p) != 12 for p in payloads):
        raise BagReadError(f"topic {topic!r}: payloads are not 12-byte CDR Float64 messages")
    arr = np.frombuffer(blob, dtype=np.uint8).reshape(-1, 12)
    kinds = arr[:, :2]
    little = (kinds[:, 0] == 0) & (kinds[:, 1] == 1)
    big = (kinds[:, 0] == 0) & (kinds[:, 1] == 0)
    if not np.all(little | big):
        raise BagReadError(f"topic {topic!r}: unknown CDR encapsulation in Float64 payloads")
    values = np.empty(len(payloads), dtype=np.float64)
    body = np.ascontiguousarray(arr[:, 4:12])
    values[little] = body[little].view("<f8").ravel()
    values[big] = body[big].view(">f8").ravel()
    return values


def read_float64(
    path: Path | str, topics: Collection[str] | None = None
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Fast read of ``std_msgs/msg/Float64`` topics: ``{topic: (t_ns int64, values float64)}``.

    With ``topics=None`` every Float64 topic of the bag is returned; a named topic of another
    type raises :class:`BagReadError`.
    """
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for topic, (msg_type, times, payloads) in _collect(path, topics).items():
        is_float64 = bool(msg_type) and msgdefs.normalize_type_name(msg_type) == FLOAT64_TYPE
        if not is_float64:
            if topics:
                raise BagReadError(f"topic {topic!r} is {msg_type or 'untyped'}, not Float64")
            continue
        out[topic] = (np.asarray(times, dtype=np.int64), decode_float64(payloads, topic))
    return out


def bag_info(path: Path | str) -> BagInfo:
    """What ``ros2 bag info`` shows, from the MCAP summary (and metadata.yaml when present).

    Every chunk is checked against its CRC: a corrupt bag raises :class:`BagCorruptError`.
    """
    files, meta = bag_files(path)
    counts: dict[str, int] = {}
    types: dict[str, str] = {}
    formats: dict[str, str] = {}
    start: int | None = None
    end: int | None = None
    total = 0
    for mcap_path in files:
        with mapped(mcap_path) as buf:
            fin = read_finished(mcap_path, buf)
            for _ in iter_chunk_records(mcap_path, buf, fin):  # every chunk's CRC
                pass
        summary = fin.summary
        stats = summary.statistics
        per_channel = dict(stats.channel_message_counts) if stats else {}
        for cid, channel in summary.channels.items():
            schema = summary.schemas.get(channel.schema_id)
            types[channel.topic] = schema.name if schema else ""
            formats[channel.topic] = channel.message_encoding
            counts[channel.topic] = counts.get(channel.topic, 0) + per_channel.get(cid, 0)
        if stats and stats.message_count:
            total += stats.message_count
            start = (
                stats.message_start_time if start is None else min(start, stats.message_start_time)
            )
            end = stats.message_end_time if end is None else max(end, stats.message_end_time)
    return BagInfo(
        files=files,
        size_bytes=sum(f.stat().st_size for f in files),
        storage_identifier=str(meta.get("storage_identifier", "mcap")) if meta else "mcap",
        ros_distro=str(meta.get("ros_distro", "")) if meta else "",
        start_ns=start or 0,
        end_ns=end or 0,
        message_count=total,
        topics=[TopicInfo(n, types[n], counts[n], formats[n]) for n in types],
        has_metadata_yaml=meta is not None,
    )


def _human_size(n: int) -> str:
    size = float(n)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024.0 or unit == "GiB":
            return f"{size:.1f} {unit}" if unit != "B" else f"{int(size)} B"
        size /= 1024.0
    return f"{n} B"  # pragma: no cover


def _stamp(t_ns: int) -> str:
    when = _dt.datetime.fromtimestamp(t_ns // 1_000_000_000, tz=_dt.UTC)
    frac = t_ns % 1_000_000_000
    return f"{when:%b %d %Y %H:%M:%S}.{frac:09d} ({t_ns // 1_000_000_000}.{frac:09d})"


def format_bag_info(info: BagInfo) -> str:
    """The text ``ros2 bag info`` prints (times are UTC)."""
    width = max((len(t.name) for t in info.topics), default=0)
    lines = [
        f"Files:             {', '.join(f.name for f in info.files)}",
        f"Bag size:          {_human_size(info.size_bytes)}",
        f"Storage id:        {info.storage_identifier}",
        f"ROS Distro:        {info.ros_distro or 'unknown'}",
        f"Duration:          {info.duration_ns / 1e9:.9f}s",
        f"Start:             {_stamp(info.start_ns)}",
        f"End:               {_stamp(info.end_ns)}",
        f"Messages:          {info.message_count}",
    ]
    prefix = "Topic information: "
    for i, t in enumerate(info.topics):
        lines.append(
            f"{prefix if i == 0 else ' ' * len(prefix)}Topic: {t.name:<{width}} | "
            f"Type: {t.msg_type} | Count: {t.message_count} | "
            f"Serialization Format: {t.serialization_format}"
        )
    if not info.topics:
        lines.append(prefix)
    if not info.has_metadata_yaml:
        lines.append("(no metadata.yaml: read from the MCAP summary only)")
    return "\n".join(lines)


@dataclass
class CheckReport:
    """``bag info --check``: every file verified whole, and metadata.yaml against the files."""

    path: Path
    files: list[Any] = field(default_factory=list)  # integrity.FileCheck per file
    problems: list[str] = field(default_factory=list)  # bag-level problems

    @property
    def ok(self) -> bool:
        """No problem anywhere."""
        return not self.problems and all(f.ok for f in self.files)

    @property
    def message_count(self) -> int:
        """Messages found in the readable chunks."""
        return sum(f.messages for f in self.files)

    def format(self) -> str:
        """Report for the command line: one line per file, then every problem."""
        lines = []
        for f in self.files:
            lines.append(
                f"{f.path.name}: {f.chunks} chunks ({f.chunks_bad} bad), {f.messages} messages"
                f"{'' if f.finished else ', unfinished'}"
            )
            lines += [f"  PROBLEM: {p}" for p in f.problems]
        lines += [f"PROBLEM: {p}" for p in self.problems]
        n_problems = len(self.problems) + sum(len(f.problems) for f in self.files)
        lines.append(
            f"check: OK, {self.message_count} messages verified"
            if self.ok
            else f"check: FAILED, {n_problems} problem(s)"
        )
        return "\n".join(lines)


def check_bag(path: Path | str) -> CheckReport:
    """Verify a bag whole (see :func:`.integrity.check_file`); problems are listed, not raised.

    Raises :class:`BagReadError` only when ``path`` is not a bag at all.
    """
    files, meta = bag_files(path)
    report = CheckReport(path=Path(path))
    for mcap_path in files:
        report.files.append(check_file(mcap_path))
    if meta is None:
        report.problems.append("no metadata.yaml (rosbag2 needs it; `bag repair` writes it)")
    elif all(f.finished and not f.chunks_bad for f in report.files):
        actual: dict[str, int] = {}
        for f in report.files:
            for cid, n in f.channel_counts.items():
                topic = f.topics.get(cid, "")
                actual[topic] = actual.get(topic, 0) + n
        total = sum(actual.values())
        if int(meta.get("message_count", -1)) != total:
            report.problems.append(
                f"metadata.yaml counts {meta.get('message_count')} messages, the files hold {total}"
            )
        for entry in meta.get("topics_with_message_count") or []:
            try:
                name = entry["topic_metadata"]["name"]
                count = int(entry["message_count"])
            except (KeyError, TypeError, ValueError):
                report.problems.append("metadata.yaml: malformed topics_with_message_count entry")
                continue
            if actual.get(name, 0) != count:
                report.problems.append(
                    f"metadata.yaml counts {count} messages on {name}, the files hold "
                    f"{actual.get(name, 0)}"
                )
    return report

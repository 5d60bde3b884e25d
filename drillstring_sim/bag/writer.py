"""rosbag2 (Jazzy, storage plugin ``mcap``) bag writer.

The layout is what ``ros2 bag record -s mcap`` produces, so that rosbag2, Foxglove, ``rosbags``
and ``mcap-ros2-support`` read the bag:

- a folder with ``metadata.yaml`` (rosbag2 ``BagMetadata`` version 9) and ``<name>_0.mcap``;
- MCAP profile ``ros2``; one schema per type (name ``pkg/msg/Type``, encoding ``ros2msg``, the
  full ``.msg`` text with nested types, see :mod:`.msgdefs`); channels with message encoding
  ``cdr`` and metadata ``offered_qos_profiles`` (YAML) and ``topic_type_hash`` (RIHS01);
- an MCAP metadata record ``rosbag2`` holding the serialised bag metadata.

Chunks are closed about every ``chunk_duration_s`` of log time (or of wall time, whichever comes
first) and flushed to the operating system, so a writer killed with SIGKILL loses at most the open
chunk; :func:`drillstring_sim.bag.repair.repair_bag` recovers the rest. Schema and channel
records are written outside the chunks, so a lost chunk never takes the channel definitions
with it.

The MCAP records are written by :mod:`.mcapfile` (with ``mcap``'s record classes) rather than
``mcap.writer.Writer``, which keeps a full chunk index object per chunk in memory (about 2 kB
with two dozen channels, 8 MiB per hour of 1 s chunks): here a chunk costs seven integers, and
its message index offsets are read back from the file when the summary is written.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

import yaml
from mcap.records import Channel, Header, Schema, Statistics

from drillstring_sim import __version__

from . import msgdefs
from .errors import BagWriteError
from .mcapfile import MAGIC, ChunkTable, OpenChunk, chunk_and_indexes, closing_bytes, record_bytes

METADATA_FILENAME = "metadata.yaml"
# Space kept free in a bag folder while recording (see drillstring_sim.node.recorder), so that a
# full disk still leaves room for the summary, footer and metadata.yaml; removed on close.
RESERVE_FILENAME = ".space_reserve"
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
ROS_DISTRO = "jazzy"
PROFILE = "ros2"
LIBRARY = f"drillstring_sim.bag {__version__} (rosbag2 mcap layout)"

# rclpy's default publisher QoS (keep last 10, reliable, volatile, no deadline/lifespan) as
# rosbag2 v9 writes it; "infinite" durations are rmw's 2^63 - 1 ns split into sec / nsec.
_INFINITE = {"sec": 9223372036, "nsec": 854775807}
DEFAULT_QOS_PROFILE: dict[str, Any] = {
    "history": "keep_last",
    "depth": 10,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": dict(_INFINITE),
    "lifespan": dict(_INFINITE),
    "liveliness": "automatic",
    "liveliness_lease_duration": dict(_INFINITE),
    "avoid_ros_namespace_conventions": False,
}

_QOS_KEYS = frozenset(DEFAULT_QOS_PROFILE)

_COMPRESSIONS = {"none": "", "": "", "zstd": "zstd", "lz4": "lz4"}


def qos_profiles_to_yaml(profiles: list[dict[str, Any]]) -> str:
    """QoS profiles as the YAML text rosbag2 stores in ``offered_qos_profiles``."""
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False).strip()


DEFAULT_QOS_YAML = qos_profiles_to_yaml([DEFAULT_QOS_PROFILE])


def parse_qos_yaml(qos_yaml: str, topic: str = "?") -> list[dict[str, Any]]:
    """Parse and check an ``offered_qos_profiles`` YAML text (a list of profile mappings)."""
    try:
        data = yaml.safe_load(qos_yaml) if qos_yaml.strip() else []
    except yaml.YAMLError as exc:
        raise BagWriteError(f"topic {topic!r}: offered QoS is not valid YAML: {exc}") from exc
    if not isinstance(data, list) or not all(isinstance(p, dict) for p in data):
        raise BagWriteError(
            f"topic {topic!r}: offered QoS YAML must be a list of profile mappings, "
            f"got {type(data).__name__}"
        )
    for profile in data:
        missing = sorted(_QOS_KEYS - set(profile))
        if missing:
            raise BagWriteError(f"topic {topic!r}: QoS profile lacks keys {missing}")
    return data


@dataclass
class _Topic:
    name: str
    msg_type: str
    channel_id: int
    qos_yaml: str
    qos_profiles: list[dict[str, Any]]
    type_hash: str
    message_count: int = 0


def bag_metadata(
    *,
    relative_file: str,
    topics: list[dict[str, Any]],
    start_ns: int,
    end_ns: int,
    message_count: int,
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping (version 9) of a single-file MCAP bag.

    ``topics`` entries hold ``name``, ``type``, ``qos_profiles`` (list), ``type_hash`` and
    ``message_count``.
    """
    duration = max(0, end_ns - start_ns) if message_count else 0
    start = start_ns if message_count else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": int(duration)},
        "starting_time": {"nanoseconds_since_epoch": int(start)},
        "message_count": int(message_count),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t["name"],
                    "type": t["type"],
                    "serialization_format": SERIALIZATION_FORMAT,
                    "offered_qos_profiles": t["qos_profiles"],
                    "type_description_hash": t["type_hash"],
                },
                "message_count": int(t["message_count"]),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [relative_file],
        "files": [
            {
                "path": relative_file,
                "starting_time": {"nanoseconds_since_epoch": int(start)},
                "duration": {"nanoseconds": int(duration)},
                "message_count": int(message_count),
            }
        ],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }


def dump_metadata_yaml(info: dict[str, Any]) -> str:
    """``metadata.yaml`` text: the mapping under the key ``rosbag2_bagfile_information``."""
    return yaml.safe_dump(
        {"rosbag2_bagfile_information": info}, sort_keys=False, default_flow_style=False
    )


def write_metadata_file(folder: Path, info: dict[str, Any]) -> Path:
    """Write ``folder/metadata.yaml`` atomically (temporary file, then rename)."""
    path = folder / METADATA_FILENAME
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(dump_metadata_yaml(info), encoding="utf-8")
    tmp.replace(path)
    return path


class BagWriter:
    """Write a rosbag2-layout MCAP bag incrementally; thread-safe.

    ``folder`` is created if needed; it must not already hold ``metadata.yaml`` or the target
    ``<storage_name>_0.mcap`` (default storage name: the folder name). ``compression`` is the
    MCAP chunk compression: ``None`` or ``"zstd"`` (rosbag2's default), ``"lz4"`` or ``"none"``.
    With ``defer_chunk_writes`` a chunk that closes is not compressed and written by the
    :meth:`write` call that closed it but waits for :meth:`write_pending` (at most one waits:
    the next close, :meth:`flush`, :meth:`close` and :meth:`abort` write or return it first).
    """

    def __init__(
        self,
        folder: Path | str,
        *,
        storage_name: str | None = None,
        chunk_duration_s: float = 1.0,
        compression: str | None = None,
        chunk_size_bytes: int = 4 * 1024 * 1024,
        defer_chunk_writes: bool = False,
        chunk_wall_s: float | None = None,
    ) -> None:
        self.folder = Path(folder)
        if not (chunk_duration_s > 0.0):
            raise BagWriteError(f"chunk_duration_s must be > 0, got {chunk_duration_s!r}")
        if chunk_size_bytes <= 0:
            raise BagWriteError(f"chunk_size_bytes must be > 0, got {chunk_size_bytes!r}")
        key = "zstd" if compression is None else compression.lower()
        if key not in _COMPRESSIONS:
            raise BagWriteError(
                f"compression {compression!r} is not one of None, 'zstd', 'lz4', 'none'"
            )
        name = storage_name if storage_name is not None else self.folder.resolve().name
        if not name or "/" in name or name.startswith("."):
            raise BagWriteError(f"storage_name {name!r} is not a valid file stem")
        if self.folder.exists() and not self.folder.is_dir():
            raise BagWriteError(f"bag folder {str(self.folder)!r} exists and is not a folder")
        self.mcap_path = self.folder / f"{name}_0.mcap"
        for existing in (self.folder / METADATA_FILENAME, self.mcap_path):
            if existing.exists():
                raise BagWriteError(
                    f"bag folder {str(self.folder)!r} already holds {existing.name}: "
                    "choose a new folder"
                )
        self.folder.mkdir(parents=True, exist_ok=True)
        self._chunk_duration_ns = round(chunk_duration_s * 1e9)
        # a slow writer closes its chunk after this much wall time too (default: as much wall
        # time as chunk_duration_s of log time; math.inf: log time only, e.g. for tests that need
        # the same chunks on any machine)
        self._chunk_wall_s = float(chunk_duration_s if chunk_wall_s is None else chunk_wall_s)
        if not self._chunk_wall_s > 0.0:
            raise BagWriteError(f"chunk_wall_s must be > 0, got {chunk_wall_s!r}")
        self._lock = threading.Lock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._compression = _COMPRESSIONS[key]
        self._chunk_size = chunk_size_bytes
        self._stream: IO[bytes] = self.mcap_path.open("wb")
        self._stream.write(MAGIC + record_bytes(Header(profile=PROFILE, library=LIBRARY)))
        self._schema_records: dict[int, Schema] = {}
        self._channel_records: dict[int, Channel] = {}
        self._channel_counts: dict[int, int] = {}
        self._chunk = OpenChunk()
        # defer_chunk_writes: a chunk that closed waits here, not yet compressed nor written,
        # until write_pending() (or the next chunk's close, flush, close, abort)
        self._defer = bool(defer_chunk_writes)
        self._closed_chunk: OpenChunk | None = None
        self._chunk_table = ChunkTable(self._compression)
        self._largest_chunk = 0
        self._unwritten = b""
        self._write_error: str | None = None  # a chunk write failed: later ones are refused
        self._closed = False
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._count = 0
        self._chunk_first_ns: int | None = None
        self._chunk_wall_start = 0.0
        self._last_ns: int | None = None
        self.metadata_path = self.folder / METADATA_FILENAME

    # -- topics -----------------------------------------------------------------------------

    def add_topic(
        self,
        topic: str,
        msg_type: str,
        qos_yaml: str | None = None,
        *,
        schema_text: str | None = None,
        type_hash: str | None = None,
    ) -> int:
        """Declare a topic; returns its MCAP channel id (the same id again for a repeat).

        ``topic`` is the fully qualified name (leading ``/``) as rosbag2 records it;
        ``msg_type`` ``pkg/msg/Type``; ``qos_yaml`` the offered QoS profiles as rosbag2 YAML
        (default: rclpy's default QoS). ``schema_text`` / ``type_hash`` override the definition
        looked up from the installed ROS packages (used when copying a bag).
        """
        if (
            not isinstance(topic, str)
            or not topic.startswith("/")
            or len(topic) < 2
            or any(c.isspace() for c in topic)
        ):
            raise BagWriteError(
                f"topic {topic!r} must be a fully qualified ROS name ('/name', no spaces)"
            )
        try:
            full_type = msgdefs.normalize_type_name(msg_type)
        except msgdefs.MessageTypeError as exc:
            raise BagWriteError(f"topic {topic!r}: {exc}") from exc
        qos_text = DEFAULT_QOS_YAML if qos_yaml is None else qos_yaml.strip()
        profiles = parse_qos_yaml(qos_text, topic)
        with self._lock:
            self._check_open()
            known = self._topics.get(topic)
            if known is not None:
                if known.msg_type != full_type:
                    raise BagWriteError(
                        f"topic {topic!r} already added with type {known.msg_type}, not {full_type}"
                    )
                return known.channel_id
            schema_id = self._schemas.get(full_type)
            if schema_id is None:
                if schema_text is None:
                    try:
                        schema_text = msgdefs.ros2msg_schema(full_type)
                    except msgdefs.MessageTypeError as exc:
                        raise BagWriteError(f"topic {topic!r}: {exc}") from exc
                schema_id = len(self._schemas) + 1
                schema = Schema(
                    id=schema_id, name=full_type, encoding="ros2msg", data=schema_text.encode()
                )
                self._schemas[full_type] = schema_id
                self._schema_records[schema_id] = schema
                self._stream.write(record_bytes(schema))
            digest = msgdefs.type_hash(full_type) if type_hash is None else type_hash
            channel_id = len(self._channel_records) + 1
            channel = Channel(
                id=channel_id,
                topic=topic,
                message_encoding=SERIALIZATION_FORMAT,
                metadata={"offered_qos_profiles": qos_text, "topic_type_hash": digest},
                schema_id=schema_id,
            )
            self._channel_records[channel_id] = channel
            self._channel_counts[channel_id] = 0
            # Definitions go into the data section outside any chunk (MCAP allows it), so
            # that every channel stays defined when a chunk is lost (repair keeps the others).
            self._stream.write(record_bytes(channel))
            self._topics[topic] = _Topic(
                name=topic,
                msg_type=full_type,
                channel_id=channel_id,
                qos_yaml=qos_text,
                qos_profiles=profiles,
                type_hash=digest,
            )
            return channel_id

    @property
    def topics(self) -> dict[str, str]:
        """Declared topics: name -> ``pkg/msg/Type``."""
        with self._lock:
            return {name: t.msg_type for name, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._count

    # -- writing ----------------------------------------------------------------------------

    def write(
        self, topic: str, t_ns: int, data: bytes, *, publish_time_ns: int | None = None
    ) -> None:
        """Append one CDR-serialised message with log time ``t_ns`` (ns, >= 0)."""
        t = int(t_ns)
        if t < 0:
            raise BagWriteError(f"topic {topic!r}: log time {t_ns!r} ns is negative")
        if not isinstance(data, bytes | bytearray | memoryview):
            raise BagWriteError(
                f"topic {topic!r}: data must be CDR bytes, got {type(data).__name__}"
            )
        pub = t if publish_time_ns is None else int(publish_time_ns)
        with self._lock:
            self._check_open()
            info = self._topics.get(topic)
            if info is None:
                raise BagWriteError(f"topic {topic!r} was not added (call add_topic first)")
            # Close the open chunk before a message that is chunk_duration_s of log time after
            # its first one, so that the messages of one log time (one output period) stay in
            # one chunk; a slow writer also closes it after chunk_duration_s of wall time.
            if self._chunk_first_ns is not None and (
                t - self._chunk_first_ns >= self._chunk_duration_ns
                or (
                    t != self._last_ns
                    and time.monotonic() - self._chunk_wall_start >= self._chunk_wall_s
                )
            ):
                self._end_chunk_locked()
            if self._chunk_first_ns is None:
                self._chunk_first_ns = t
                self._chunk_wall_start = time.monotonic()
            self._chunk.add_message(info.channel_id, t, pub, data)
            if self._chunk.size > self._chunk_size:
                self._end_chunk_locked()
            self._channel_counts[info.channel_id] += 1
            info.message_count += 1
            self._count += 1
            self._last_ns = t
            self._start_ns = t if self._start_ns is None else min(self._start_ns, t)
            self._end_ns = t if self._end_ns is None else max(self._end_ns, t)

    def flush(self) -> None:
        """Close the open chunk and hand everything written to the operating system."""
        with self._lock:
            self._check_open()
            self._flush_locked()

    def write_pending(self) -> bool:
        """Compress and write the chunk that closed and waits (``defer_chunk_writes``), and hand
        it to the operating system; False when none waits (or the bag is closed: a background
        writer may come after :meth:`close` or :meth:`abort`).

        The compression runs outside the writer's lock: :meth:`write` goes on meanwhile (the
        node's recorder calls this from a thread of its own, so that compressing a chunk,
        milliseconds once per chunk, never holds up the stepping thread). When the chunk was
        written by someone else meanwhile (the next chunk's close, :meth:`flush`,
        :meth:`close`, :meth:`abort`), the work is dropped and this returns False."""
        with self._lock:
            chunk = self._closed_chunk
            if self._closed or chunk is None:
                return False
            chunk.data()  # closes its builder here, under the lock (data() is not thread-safe)
        packed = chunk_and_indexes(chunk, self._compression)
        with self._lock:
            if self._closed or self._closed_chunk is not chunk:
                return False
            self._closed_chunk = None
            self._write_chunk_locked(chunk, packed)
            self._stream.flush()
            return True

    @property
    def chunk_waiting(self) -> bool:
        """Whether a closed chunk waits for :meth:`write_pending`."""
        return self._closed_chunk is not None

    def _end_chunk_locked(self) -> None:
        """Close the open chunk: written now, or, deferred, left to wait (one at most: a chunk
        still waiting is written first)."""
        if not self._defer:
            self._flush_locked()
            return
        if self._closed_chunk is not None:
            self._write_closed_locked()
            self._stream.flush()
        if self._chunk.count:
            self._closed_chunk = self._chunk
            self._chunk = OpenChunk()
        self._chunk_first_ns = None

    def _write_closed_locked(self) -> None:
        chunk = self._closed_chunk
        if chunk is not None:
            self._closed_chunk = None
            self._write_chunk_locked(chunk)

    def _write_chunk_locked(
        self, chunk: OpenChunk, packed: tuple[bytes, int, int, int] | None = None
    ) -> None:
        """Write ``chunk`` (compressed now, or ``packed``: what chunk_and_indexes returned)."""
        if not chunk.count:
            return
        offset = self._stream.tell()
        if packed is None:
            packed = chunk_and_indexes(chunk, self._compression)
        blob, length, compressed, uncompressed = packed
        if self._write_error is not None:
            # an earlier chunk's write failed (perhaps in another thread: write_pending): the
            # file ends in a torn chunk; this one joins the records abort() hands over
            self._unwritten += blob
            raise BagWriteError(
                f"bag {str(self.mcap_path)!r}: an earlier chunk write failed "
                f"({self._write_error}); abort() and finish the bag in place"
            )
        self._unwritten = blob  # kept until written: abort() hands it over
        try:
            self._stream.write(blob)
        except OSError as exc:
            self._write_error = str(exc) or type(exc).__name__
            raise
        self._unwritten = b""
        self._largest_chunk = max(self._largest_chunk, len(blob))
        self._chunk_table.add(
            chunk.start_ns,
            chunk.end_ns,
            offset,
            length,
            len(blob) - length,
            compressed,
            uncompressed,
        )

    def _flush_locked(self) -> None:
        self._write_closed_locked()  # a waiting chunk precedes the open one in the file
        chunk = self._chunk
        self._chunk = OpenChunk()
        self._write_chunk_locked(chunk)
        self._stream.flush()
        self._chunk_first_ns = None

    def _check_open(self) -> None:
        if self._closed:
            raise BagWriteError(f"bag {str(self.mcap_path)!r} is already closed")

    # -- closing ----------------------------------------------------------------------------

    def metadata(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping for what has been written so far."""
        topics = [
            {
                "name": t.name,
                "type": t.msg_type,
                "qos_profiles": t.qos_profiles,
                "type_hash": t.type_hash,
                "message_count": t.message_count,
            }
            for t in self._topics.values()
        ]
        return bag_metadata(
            relative_file=self.mcap_path.name,
            topics=topics,
            start_ns=self._start_ns or 0,
            end_ns=self._end_ns or 0,
            message_count=self._count,
        )

    @property
    def largest_chunk_bytes(self) -> int:
        """The largest chunk written so far, with its message indexes (bytes in the file)."""
        return self._largest_chunk

    @property
    def bytes_written(self) -> int:
        """Size of the MCAP file so far (bytes handed to the stream, buffered or not)."""
        with self._lock:
            return 0 if self._stream.closed else self._stream.tell()

    def abort(self) -> bytes:
        """Give up after a write error: close the file as it is, without footer or metadata.

        The file then holds every chunk completed before the error (and perhaps a torn one);
        :func:`drillstring_sim.bag.repair.finish_in_place` or ``bag repair`` finishes it.
        Returns the records not on disk (the chunk whose write failed, a closed chunk that
        waits for :meth:`write_pending` and the open chunk, in file order, as complete chunk
        and message index records) for ``finish_in_place(pending=...)``.
        """
        with self._lock:
            pending = self._unwritten
            for chunk in (self._closed_chunk, self._chunk):
                if chunk is not None and chunk.count:
                    pending += chunk_and_indexes(chunk, self._compression)[0]
            self._unwritten = b""
            self._closed_chunk = None
            self._chunk = OpenChunk()
            self._closed = True
            try:
                self._stream.close()
            except OSError:
                pass  # the buffered tail could not be written (the file is closed anyway)
            return pending

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` has run."""
        return self._closed

    def close(self) -> None:
        """Write the summary, footer and ``metadata.yaml``; a second call does nothing."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            info = self.metadata()
            try:
                self._flush_locked()
                with self.mcap_path.open("rb") as back:
                    indexes = self._chunk_table.chunk_indexes(back)
                self._stream.write(
                    closing_bytes(
                        self._stream.tell(),
                        schemas=self._schema_records.values(),
                        channels=self._channel_records.values(),
                        statistics=self._statistics(),
                        chunk_indexes=indexes,
                        rosbag2_metadata_yaml=yaml.safe_dump(
                            info, sort_keys=False, default_flow_style=False
                        ),
                    )
                )
                self._stream.flush()
            finally:
                self._stream.close()
            write_metadata_file(self.folder, info)

    def _statistics(self) -> Statistics:
        return Statistics(
            message_count=self._count,
            schema_count=len(self._schema_records),
            channel_count=len(self._channel_records),
            attachment_count=0,
            metadata_count=1,
            chunk_count=len(self._chunk_table),
            message_start_time=self._start_ns or 0,
            message_end_time=self._end_ns or 0,
            channel_message_counts=dict(self._channel_counts),
        )

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

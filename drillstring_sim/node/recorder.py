"""The live node's recorder: a thread-safe wrapper of :class:`~drillstring_sim.bag.BagWriter`
that never lets a write error crash the node or lose what was already written.

- **Free space at start**: recording does not start when the bag folder's file system has less
  than ``min_free_bytes`` free (node parameter ``record_min_free_mb``): one clear error line,
  and the node exits with code 2 before anything is published.
- **Running low**: about twice a second, and every time an eighth of the running margin has
  been written since the last look (a fast writer must not fill the margin between two looks),
  the free space is looked at; below a quarter of the start margin the recorder stops
  *cleanly*: the bag is closed as usual (footer, summary, ``metadata.yaml``), nothing written
  is lost.
- **Write errors** (disk full despite that, I/O errors, a removed folder): the bag is closed as
  it is and finished in place (:func:`drillstring_sim.bag.finish_in_place`: the torn tail, at
  most the chunk being written, is cut and the summary appended). A *space reserve* file kept
  in the bag folder (:data:`~drillstring_sim.bag.writer.RESERVE_FILENAME`, grown with the bag)
  is deleted first, so that the summary and ``metadata.yaml`` fit even on a full disk. If even
  that fails the bag is left for ``drillstring-sim bag repair`` (one step).
- In every case one error line says what happened and what the bag holds, and the policy
  ``on_record_error`` decides: ``stop`` (the node stops, exit code 3) or ``continue`` (the
  simulation goes on unrecorded; the node still exits with code 3 at the end so that scripts
  notice the incomplete record).
- **Chunk writes off the stepping thread**: a chunk that closes (one per second of log time) is
  compressed and written by a thread of the recorder (``bag_chunks``), not by the write that
  closed it: compressing and writing one chunk takes milliseconds (up to 13 ms measured at
  1 kHz), more than a 1 kHz period (issue 11, jitter and latency). A write error there is
  handled as one in :meth:`Recorder.write`.

Nothing here imports rclpy: the node passes its logger's methods.
"""

from __future__ import annotations

import os
import shutil
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from drillstring_sim.bag.errors import BagError
from drillstring_sim.bag.repair import finish_in_place
from drillstring_sim.bag.writer import RESERVE_FILENAME, BagWriter

RECORD_ERROR_POLICIES = ("stop", "continue")
EXIT_RECORD_ERROR = 3  # sim_node exit code when recording stopped on an error
RUNNING_MARGIN_FRACTION = 0.25  # stop cleanly below this fraction of the start margin
CHECK_PERIOD_S = 0.5  # how often free space and the reserve are looked at
MIN_CHECK_EVERY_BYTES = 64 * 1024  # ... and at least every this many bytes written (or more)
RESERVE_BASE_BYTES = 256 * 1024  # summary + metadata.yaml of a short bag, generously
RESERVE_PER_BYTE = 1 / 32  # the summary grows with the chunks (~0.5 kB per 1 s chunk)
RESERVE_STEP_BYTES = 256 * 1024
# The reserve also holds this many of the largest chunks written so far: a write error leaves
# the chunk whose write failed and the open chunk to append before the summary, and a clean
# stop (the reserve cannot grow) writes the open chunk; with room for them nothing recorded is
# lost (at 1 kHz a 1 s chunk is about 0.5 MB).
RESERVE_CHUNKS = 2
CHUNK_WRITER_JOIN_S = 10.0  # close() waits this long at most for a chunk being written

Topic = tuple[str, str, str | None]  # (resolved name, pkg/msg/Type, offered QoS YAML)


class RecorderError(RuntimeError):
    """Recording cannot start (folder, free space, topics); the message is one line."""


class RecorderCancelled(RecorderError):
    """A stop was requested (signal) before the bag was opened: nothing was created."""


def free_bytes(path: Path) -> int:
    """Free bytes for an unprivileged writer on the file system holding ``path`` (or the
    nearest existing parent)."""
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return shutil.disk_usage(p).free


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.strerror:
        where = f" ({exc.filename})" if exc.filename else ""
        return f"[Errno {exc.errno}] {exc.strerror}{where}"
    return " ".join(str(exc).split()) or type(exc).__name__


class Recorder:
    """Records every message of a session; see the module docstring.

    Build with :meth:`open`. :meth:`write` may be called from any thread.
    """

    def __init__(
        self,
        writer: BagWriter,
        *,
        min_free_bytes: int,
        on_error: str,
        log_info: Callable[[str], None],
        log_error: Callable[[str], None],
        on_stop: Callable[[], None],
    ) -> None:
        self._bag = writer
        self.folder = writer.folder
        self.on_error = on_error
        self._min_running = int(min_free_bytes * RUNNING_MARGIN_FRACTION)
        self._log_info = log_info
        self._log_error = log_error
        self._on_stop = on_stop
        self._lock = threading.RLock()
        self._active = True
        self.failure: str | None = None
        self.dropped = 0  # messages not recorded after the recorder stopped
        self._next_check = 0.0
        # (with a margin of 0, record_min_free_mb:=0, not at every message: a statvfs each)
        self._check_every_bytes = max(MIN_CHECK_EVERY_BYTES, self._min_running // 8)
        self._unchecked_bytes = 0  # recorded since the last space check (uncompressed)
        self._reserve_path = self.folder / RESERVE_FILENAME
        self._reserve_size = 0
        # the chunk writer thread: woken by write() when a chunk waits
        self._chunk_wake = threading.Event()
        self._chunk_thread = threading.Thread(
            target=self._chunk_loop, name="bag_chunks", daemon=True
        )
        self._chunk_thread.start()

    @classmethod
    def open(
        cls,
        folder: Path,
        topics: list[Topic],
        *,
        min_free_bytes: int,
        on_error: str = "stop",
        log_info: Callable[[str], None] = print,
        log_error: Callable[[str], None] = print,
        on_stop: Callable[[], None] = lambda: None,
        cancelled: threading.Event | None = None,
        chunk_duration_s: float = 1.0,
    ) -> Recorder:
        """Check the free space, create the bag in ``folder`` with its topics and the reserve.

        Raises :class:`RecorderError` (nothing left behind) or :class:`RecorderCancelled`.
        """
        if on_error not in RECORD_ERROR_POLICIES:
            raise RecorderError(f"on_record_error {on_error!r} is not one of stop, continue")
        if cancelled is not None and cancelled.is_set():
            raise RecorderCancelled("stop requested before recording started")
        try:
            free = free_bytes(folder)
        except OSError as exc:
            raise RecorderError(
                f"cannot look at the free space of {str(folder)!r}: {_one_line(exc)}"
            ) from exc
        if free < min_free_bytes:
            raise RecorderError(
                f"only {free / 2**20:.1f} MiB free for the bag in {str(folder.parent)!r}, "
                f"recording needs at least {min_free_bytes / 2**20:.1f} MiB "
                "(parameter record_min_free_mb)"
            )
        existed = folder.exists()
        writer: BagWriter | None = None
        rec: Recorder | None = None
        try:
            writer = BagWriter(folder, chunk_duration_s=chunk_duration_s, defer_chunk_writes=True)
            for name, msg_type, qos in topics:
                writer.add_topic(name, msg_type, qos)
            rec = cls(
                writer,
                min_free_bytes=min_free_bytes,
                on_error=on_error,
                log_info=log_info,
                log_error=log_error,
                on_stop=on_stop,
            )
            rec._grow_reserve(RESERVE_BASE_BYTES)
            writer.flush()
        except (BagError, OSError) as exc:
            if rec is not None:
                rec._active = False
                rec._stop_chunk_writer()
            if writer is not None:
                writer.abort()
            if not existed:
                shutil.rmtree(folder, ignore_errors=True)
            raise RecorderError(
                f"cannot create the bag in {str(folder)!r}: {_one_line(exc)}"
            ) from exc
        return rec

    # -- state ---------------------------------------------------------------------------------

    @property
    def active(self) -> bool:
        """Whether messages are still being recorded."""
        return self._active

    @property
    def message_count(self) -> int:
        """Messages written to the bag."""
        return self._bag.message_count

    @property
    def mcap_path(self) -> Path:
        """The bag's MCAP file."""
        return self._bag.mcap_path

    # -- writing -------------------------------------------------------------------------------

    def add_topic(self, topic: str, msg_type: str, qos_yaml: str | None = None) -> None:
        """Declare one more topic (an extra output registered after the bag was opened)."""
        with self._lock:
            if not self._active:
                return
            try:
                self._bag.add_topic(topic, msg_type, qos_yaml)
            except (OSError, BagError) as exc:
                self._fail(exc)

    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Record one message; after a failure (or close) the message is only counted."""
        with self._lock:
            if not self._active:
                self.dropped += 1
                return
            try:
                self._bag.write(topic, t_ns, data)
                now = time.monotonic()
                # the message sizes before compression: at least what reaches the file, so the
                # space is checked at least every eighth of the margin (and no file position is
                # asked for each message: a syscall per message in the stepping thread)
                self._unchecked_bytes += len(data)
                if now >= self._next_check or self._unchecked_bytes >= self._check_every_bytes:
                    self._next_check = now + CHECK_PERIOD_S
                    self._unchecked_bytes = 0
                    self._check_space()
            except (OSError, BagError) as exc:
                self._fail(exc)
                return
        if self._bag.chunk_waiting:  # the write closed a chunk: the chunk writer takes it
            self._chunk_wake.set()

    def _chunk_loop(self) -> None:
        """The chunk writer thread: compress and write each chunk that closes. It holds the
        recorder's lock only to report an error (so write() never waits for a compression);
        the writer's own lock orders it with the writes, the next close and close()."""
        while True:
            self._chunk_wake.wait()
            self._chunk_wake.clear()
            if not self._active:
                return
            try:
                self._bag.write_pending()
            except Exception as exc:  # I/O, BagError, a compressor's error: recording fails
                with self._lock:
                    if self._active:
                        self._fail(exc)
                return

    def _stop_chunk_writer(self) -> None:
        """End the chunk writer thread (after ``_active`` went False); wait for it unless this
        is that thread (an error it reports stops the recorder from within)."""
        self._chunk_wake.set()
        if self._chunk_thread is not threading.current_thread():
            self._chunk_thread.join(timeout=CHUNK_WRITER_JOIN_S)

    def _check_space(self) -> None:
        """Grow the reserve with the bag; stop cleanly when the disk runs low."""
        target = (
            RESERVE_BASE_BYTES
            + int(self._bag.bytes_written * RESERVE_PER_BYTE)
            + RESERVE_CHUNKS * self._bag.largest_chunk_bytes
        )
        if target > self._reserve_size:
            try:
                self._grow_reserve(max(target, self._reserve_size + RESERVE_STEP_BYTES))
            except OSError as exc:  # the disk is full, but the reserve still holds the space
                self._stop_cleanly(f"no space to grow the space reserve ({_one_line(exc)})")
                return
        free = free_bytes(self.folder)
        if free < self._min_running:
            self._stop_cleanly(
                f"only {free / 2**20:.2f} MiB left on the bag's file system (below "
                f"{self._min_running / 2**20:.2f} MiB, a quarter of record_min_free_mb)"
            )

    def _grow_reserve(self, size: int) -> None:
        fd = os.open(self._reserve_path, os.O_WRONLY | os.O_CREAT, 0o644)
        try:
            os.posix_fallocate(fd, 0, size)
        finally:
            os.close(fd)
        self._reserve_size = size

    def _release_reserve(self) -> None:
        try:
            self._reserve_path.unlink(missing_ok=True)
        except OSError:
            pass
        self._reserve_size = 0

    # -- stopping ------------------------------------------------------------------------------

    def _policy_text(self) -> str:
        if self.on_error == "stop":
            return "on_record_error=stop: the node stops (exit code 3)"
        return "on_record_error=continue: the simulation continues without recording"

    def _stop_cleanly(self, reason: str) -> None:
        self._active = False
        self._chunk_wake.set()  # the chunk writer ends (close() writes a waiting chunk)
        self.failure = reason
        self._release_reserve()
        try:
            self._bag.close()
            state = f"bag {self.folder} closed with {self._bag.message_count} messages"
        except (OSError, BagError):
            state = self._finish(self._bag.abort())
        self._log_error(f"recording stopped: {reason}; {state}; {self._policy_text()}")
        if self.on_error == "stop":
            self._on_stop()

    def _fail(self, exc: BaseException) -> None:
        self._active = False
        self._chunk_wake.set()  # the chunk writer ends (a compression under way is dropped)
        self.failure = _one_line(exc)
        pending = self._bag.abort()
        self._release_reserve()
        state = self._finish(pending)
        self._log_error(
            f"recording stopped: write error {self.failure}; {state}; {self._policy_text()}"
        )
        if self.on_error == "stop":
            self._on_stop()

    def _finish(self, pending: bytes) -> str:
        """Finish the aborted bag in place (with the records the writer could not write, when
        they fit); the text says what it holds."""
        try:
            report = finish_in_place(self._bag.mcap_path, pending=pending)
        except (BagError, OSError) as exc:
            return (
                f"bag {self.folder} left unfinished ({_one_line(exc)}): run "
                f"`drillstring-sim bag repair {self.folder}` once space is free"
            )
        lost = self._bag.message_count - report.message_count
        return f"bag {self.folder} finalised with {report.message_count} messages" + (
            f" ({lost} buffered when the error came were lost)" if lost > 0 else ""
        )

    def close(self) -> None:
        """Finalise the bag (footer, metadata.yaml); a second call, or after a failure, does
        nothing."""
        with self._lock:
            if not self._active:
                return
            self._active = False
        # a chunk being written is finished first; outside the lock, which the writer thread
        # may be waiting for (an error it met is then the bag's: close() below reports it)
        self._stop_chunk_writer()
        with self._lock:
            self._release_reserve()
            try:
                self._bag.close()
            except (OSError, BagError) as exc:
                self.failure = _one_line(exc)
                state = self._finish(self._bag.abort())
                self._log_error(f"recording: closing the bag failed: {self.failure}; {state}")
                return
            self._log_info(f"bag {self.folder} closed ({self._bag.message_count} messages)")

    def discard(self) -> None:
        """Close and delete the bag (a session stopped before its first period)."""
        with self._lock:
            self._active = False
        self._stop_chunk_writer()
        with self._lock:
            self._release_reserve()
            self._bag.abort()
            shutil.rmtree(self.folder, ignore_errors=True)


def shareable_node_params(node_params: dict[str, Any], cwd: Path | None = None) -> dict[str, Any]:
    """Node parameters as published on /sim/config and recorded: no absolute local paths.

    Any participant of the ROS domain can read /sim/config (docs/security.md), and bags travel:
    ``config_file`` and ``bag_dir`` are given relative to the working directory when they lie
    under it; otherwise ``config_file`` keeps only its file name and ``bag_dir`` is left out.
    """
    here = (cwd or Path.cwd()).resolve()
    out = dict(node_params)
    for key in ("config_file", "bag_dir"):
        value = out.get(key)
        if not isinstance(value, str) or not value:
            continue
        path = Path(value)
        if not path.is_absolute():
            continue
        try:
            out[key] = str(path.resolve().relative_to(here))
        except ValueError:
            if key == "config_file":
                out[key] = path.name
            else:
                del out[key]
    return out

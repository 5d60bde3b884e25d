"""Recording that loses nothing: disk full, write errors, repair on a full disk, signals at any
moment of start-up, no local paths on /sim/config.

Disk-full cases use a small tmpfs (mounting needs root; skipped otherwise) and injected write
errors.
"""

from __future__ import annotations

import errno
import os
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64

from drillstring_sim.bag import BagRepairError, check_bag, read_float64, repair_bag
from drillstring_sim.node.recorder import Recorder, RecorderError, shareable_node_params

COARSE = "overrides:=['numerics.element_length_m=50']"
TOPICS = [("/x", "std_msgs/msg/Float64", None), ("/y", "std_msgs/msg/Float64", None)]


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 2 MiB tmpfs, unmounted at the end."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    res = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
    )
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


class _Log:
    def __init__(self) -> None:
        self.info: list[str] = []
        self.error: list[str] = []


def _open(folder: Path, log: _Log, **kw: Any) -> Recorder:
    return Recorder.open(
        folder,
        TOPICS,
        log_info=log.info.append,
        log_error=log.error.append,
        **kw,
    )


def _fill_disk(path: Path) -> None:
    """Take every free block of the file system (unbuffered writes until ENOSPC)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        while True:
            os.write(fd, b"\0" * 4096)
    except OSError as exc:
        assert exc.errno == errno.ENOSPC
    finally:
        os.close(fd)


def test_free_space_check_refuses_to_start(tmp_path: Path) -> None:
    log = _Log()
    with pytest.raises(RecorderError, match=r"record_min_free_mb"):
        _open(tmp_path / "bag", log, min_free_bytes=2**62)
    assert not (tmp_path / "bag").exists()


def test_low_space_stops_cleanly_losing_nothing(small_disk: Path) -> None:
    log = _Log()
    stopped: list[bool] = []
    rec = _open(
        small_disk / "bag",
        log,
        min_free_bytes=1800 * 1024,  # stop cleanly below 450 KiB free
        chunk_duration_s=0.002,
        on_stop=lambda: stopped.append(True),
    )
    rng = random.Random(1)
    for i in range(200_000):
        if not rec.active:
            break
        rec.write("/x", i * 1_000_000, serialize_message(Float64(data=float(i))))
        rec.write("/y", i * 1_000_000, serialize_message(Float64(data=rng.random())))
        if i % 200 == 0:
            time.sleep(0.01)  # let the space check run
    assert not rec.active and stopped == [True]
    assert len(log.error) == 1 and "recording stopped" in log.error[0]
    report = check_bag(small_disk / "bag")
    assert report.ok, (report.format(), log.error)
    _, x = read_float64(small_disk / "bag", ["/x"])["/x"]
    # clean stop: every message handed to the recorder is in the bag
    assert report.message_count == rec.message_count
    assert x.tolist() == [float(i) for i in range(len(x))]
    rec.close()  # after a stop, close does nothing
    assert not (small_disk / "bag" / ".space_reserve").exists()


def test_low_space_during_recording_uses_the_reserve(small_disk: Path) -> None:
    """The disk fills up (another writer): the reserve cannot grow, the stop is clean."""
    log = _Log()
    rec = _open(small_disk / "bag", log, min_free_bytes=0, chunk_duration_s=0.05)
    _fill_disk(small_disk / "fill")
    for i in range(20_000):
        rec.write("/x", i * 1_000_000, serialize_message(Float64(data=float(i))))
        if not rec.active:
            break
    assert not rec.active and "space reserve" in (rec.failure or "")
    assert len(log.error) == 1 and "closed with" in log.error[0]
    report = check_bag(small_disk / "bag")
    assert report.ok and report.message_count == rec.message_count


def test_disk_full_write_error_finalises_what_was_written(
    small_disk: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from drillstring_sim.node import recorder as recorder_mod

    # no reserve growth and no free-space stop: the write itself meets the full disk
    monkeypatch.setattr(recorder_mod, "RESERVE_PER_BYTE", 0.0)
    monkeypatch.setattr(recorder_mod, "RESERVE_CHUNKS", 0)
    log = _Log()
    rec = _open(small_disk / "bag", log, min_free_bytes=0, chunk_duration_s=0.05)
    _fill_disk(small_disk / "fill")
    rng = random.Random(2)
    for i in range(20_000):
        rec.write("/x", i * 1_000_000, serialize_message(Float64(data=float(i))))
        rec.write("/y", i * 1_000_000, serialize_message(Float64(data=rng.random())))
        if not rec.active:
            break
    assert not rec.active and rec.failure and "No space left" in rec.failure
    assert len(log.error) == 1 and "finalised" in log.error[0], log.error
    report = check_bag(small_disk / "bag")
    assert report.ok, report.format()
    # the finalised bag holds everything written: the chunk whose write failed is appended
    # after the cut once the reserve is freed
    _, x = read_float64(small_disk / "bag", ["/x"])["/x"]
    assert x.tolist() == [float(i) for i in range(len(x))]
    assert report.message_count == rec.message_count, log.error
    before = rec.dropped  # messages after the failure are counted, never raise
    rec.write("/x", 10**12, serialize_message(Float64(data=1.0)))
    assert rec.dropped == before + 1


class _FailingStream:
    """The bag's file stream, failing every write after ``ok_writes`` (an I/O error)."""

    def __init__(self, real: Any, ok_writes: int) -> None:
        self.real = real
        self.ok_writes = ok_writes
        self.failed_in: list[str] = []

    def write(self, blob: bytes) -> int:
        if self.ok_writes <= 0:
            self.failed_in.append(threading.current_thread().name)
            raise OSError(errno.EIO, "injected I/O error")
        self.ok_writes -= 1
        return self.real.write(blob)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.real, name)


def test_chunk_writer_thread_write_error_finalises_what_was_written(tmp_path: Path) -> None:
    """Chunks are compressed and written by the recorder's thread (bag_chunks), not by the
    write() that closed them: a write error there stops the recorder as one in write() does
    (one error line, the bag finished in place with every message handed over, later
    messages counted as dropped), and write() never waited for a compression."""
    log = _Log()
    stopped: list[bool] = []
    rec = _open(
        tmp_path / "bag",
        log,
        min_free_bytes=0,
        chunk_duration_s=0.01,
        on_stop=lambda: stopped.append(True),
    )
    bag = rec._bag
    stream = _FailingStream(bag._stream, ok_writes=5)
    bag._stream = stream
    deadline = time.monotonic() + 20.0
    i = 0
    while rec.active and time.monotonic() < deadline:
        rec.write("/x", i * 1_000_000, serialize_message(Float64(data=float(i))))
        i += 1
        while bag.chunk_waiting and time.monotonic() < deadline:  # as at 1 s chunks: the
            time.sleep(0.0005)  # thread writes each chunk before the next one closes
    assert rec._chunk_thread is not None
    rec._chunk_thread.join(timeout=10)  # it reports the error, then ends
    assert not rec._chunk_thread.is_alive()
    assert not rec.active and stopped == [True]
    assert stream.failed_in and stream.failed_in[0] == "bag_chunks"
    assert rec.failure and "injected I/O error" in rec.failure
    assert len(log.error) == 1 and "finalised" in log.error[0], log.error
    report = check_bag(tmp_path / "bag")
    assert report.ok, report.format()
    _, x = read_float64(tmp_path / "bag", ["/x"])["/x"]
    assert report.message_count == rec.message_count and rec.message_count > 50
    assert x.tolist() == [float(k) for k in range(len(x))]
    assert rec.dropped == i - rec.message_count
    rec.close()  # after a failure: nothing


def test_open_failing_after_the_chunk_writer_started_leaves_no_thread(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Recorder.open fails after the recorder (and its chunk writer thread) exists, e.g. the
    space reserve cannot be made: RecorderError at once, the thread ended, nothing left."""

    def no_reserve(self: Recorder, size: int) -> None:
        raise OSError(errno.ENOSPC, "no space for the reserve")

    monkeypatch.setattr(Recorder, "_grow_reserve", no_reserve)
    t0 = time.monotonic()
    with pytest.raises(RecorderError, match="no space for the reserve"):
        _open(tmp_path / "bag", _Log(), min_free_bytes=0)
    assert time.monotonic() - t0 < 5.0
    assert not any(t.name == "bag_chunks" and t.is_alive() for t in threading.enumerate())
    assert not (tmp_path / "bag").exists()


def test_recorder_close_writes_every_chunk_and_ends_its_thread(tmp_path: Path) -> None:
    """close() while chunks wait and are being compressed: the bag holds every message, the
    chunk writer thread ends, and a write after close is only counted."""
    log = _Log()
    rec = _open(tmp_path / "bag", log, min_free_bytes=0, chunk_duration_s=0.005)
    n = 3000
    for i in range(n):
        rec.write("/x", i * 1_000_000, serialize_message(Float64(data=float(i))))
    rec.close()
    assert rec._chunk_thread is not None and not rec._chunk_thread.is_alive()
    assert not log.error and len(log.info) == 1
    report = check_bag(tmp_path / "bag")
    assert report.ok and report.message_count == n
    _, x = read_float64(tmp_path / "bag", ["/x"])["/x"]
    assert x.tolist() == [float(i) for i in range(n)]
    rec.write("/x", n * 1_000_000, serialize_message(Float64(data=0.0)))
    assert rec.dropped == 1


def test_repair_on_a_full_disk_finishes_in_place(small_disk: Path, tmp_path: Path) -> None:
    """A recorder killed on a full disk: repair cannot copy, so it finishes the file in place."""
    from test_bag import write_sample_bag

    src = tmp_path / "src"
    write_sample_bag(src, seconds=20.0)
    data = (src / "src_0.mcap").read_bytes()
    folder = small_disk / "killed"
    folder.mkdir()
    mcap = folder / "killed_0.mcap"
    mcap.write_bytes(data[: int(len(data) * 0.8)])  # torn: no footer, no metadata.yaml
    _fill_disk(small_disk / "fill")
    before = mcap.read_bytes()
    with pytest.raises(BagRepairError, match=r"needs about \d+ bytes free"):
        repair_bag(folder)  # a full disk: says what it needs, changes nothing
    assert mcap.read_bytes() == before and sorted(p.name for p in folder.iterdir()) == [mcap.name]
    os.truncate(small_disk / "fill", os.path.getsize(small_disk / "fill") - 64 * 1024)
    report = repair_bag(folder)  # nearly full: too little for a copy, enough in place
    assert report.in_place and report.message_count > 0
    assert check_bag(folder).ok
    # and again: nothing to do
    assert repair_bag(folder).already_valid


def test_node_on_a_full_disk_exits_3_with_one_error_line(start_node: Any, small_disk: Path) -> None:
    node = start_node(
        "-p",
        COARSE,
        "-p",
        f"bag_dir:={small_disk}",
        "-p",
        "record_min_free_mb:=0.0",
        "-p",
        "publish_rate_hz:=1000.0",
        "-p",
        "duration_s:=60.0",
    )
    try:
        rc = node.proc.wait(60)
    except subprocess.TimeoutExpired:
        node.stop(signal.SIGTERM)
        raise AssertionError(
            f"the node did not stop on a full disk:\n{node.output()[-2000:]}"
        ) from None
    out = node.output()
    assert rc == 3, out[-3000:]
    assert "Traceback" not in out
    errors = [ln for ln in out.splitlines() if "[ERROR]" in ln]
    assert len(errors) == 1 and "No space left on device" in errors[0], errors
    (bag,) = [p for p in small_disk.iterdir() if p.is_dir()]
    assert (bag / "metadata.yaml").is_file()
    assert check_bag(bag).ok


def test_node_refuses_to_start_below_the_free_space_margin(
    start_node: Any, small_disk: Path
) -> None:
    node = start_node("-p", COARSE, "-p", f"bag_dir:={small_disk}")
    rc = node.proc.wait(60)
    out = node.output()
    assert rc == 2 and "Traceback" not in out
    assert "record_min_free_mb" in out.strip().splitlines()[-1]
    assert not any(small_disk.iterdir())


def test_sim_config_holds_no_absolute_local_paths(tmp_path: Path) -> None:
    node = {"config_file": str(tmp_path / "case.yaml"), "bag_dir": str(tmp_path / "b"), "x": 1}
    out = shareable_node_params(node, cwd=tmp_path)
    assert out == {"config_file": "case.yaml", "bag_dir": "b", "x": 1}
    out = shareable_node_params(node, cwd=tmp_path / "elsewhere")
    assert out == {"config_file": "case.yaml", "x": 1}
    assert shareable_node_params({"config_file": "", "bag_dir": "bags"}) == {
        "config_file": "",
        "bag_dir": "bags",
    }


# -- signals during start-up -------------------------------------------------------------------


def _launch(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "drillstring_sim.node.launch", "--ros-args", *args],
        env=env,
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )


def _catches_sigterm(pid: int) -> bool:
    """Whether the process has installed its own SIGTERM handler (Python has none by default):
    the package's stop handlers are in place."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    except OSError:
        pass
    return False


@pytest.fixture(scope="module")
def startup_times(
    ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory
) -> tuple[float, float]:
    """(seconds until the stop handlers are installed, seconds until the first periods)."""
    cwd = tmp_path_factory.mktemp("probe")
    proc = _launch(["-p", COARSE, "-p", f"bag_dir:={cwd / 'bags'}"], ros_env, cwd)
    t0 = time.monotonic()
    ready = None
    assert proc.stdout is not None
    os.set_blocking(proc.stdout.fileno(), False)
    seen = b""
    try:
        while time.monotonic() - t0 < 90:
            if ready is None and _catches_sigterm(proc.pid):
                ready = time.monotonic() - t0
            seen += proc.stdout.read() or b""
            if b"recording to bag" in seen:
                assert ready is not None
                return ready, time.monotonic() - t0 + 0.3
            time.sleep(0.002)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(20)
    raise AssertionError(f"the node did not start: {seen.decode(errors='replace')[-2000:]}")


def _check_folder(bag_dir: Path) -> list[str]:
    """Problems of the bags under bag_dir: every bag must be finished and pass its check."""
    problems = []
    if not bag_dir.exists():
        return problems
    for folder in bag_dir.iterdir():
        if not (folder / "metadata.yaml").is_file():
            problems.append(f"{folder.name}: stub bag without metadata.yaml {os.listdir(folder)}")
            continue
        report = check_bag(folder)
        if not report.ok:
            problems.append(f"{folder.name}: {report.format()}")
    return problems


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_at_any_moment_of_start_up(
    ros_env: dict[str, str], tmp_path: Path, sig: int, startup_times: tuple[float, float]
) -> None:
    """The signal at evenly spread moments from the program's first code to its first periods:
    exit 0, no traceback, no stub bag (bounded: 6 launches, each within 30 s). A signal before
    that (the interpreter's own start-up) must leave no file either."""
    ready, started = startup_times
    bag_dir = tmp_path / "bags"
    failures = []
    moments = [None] + [ready + (started - ready) * k / 4 for k in range(5)]
    for i, delay in enumerate(moments):
        proc = _launch(["-p", COARSE, "-p", f"bag_dir:={bag_dir}"], ros_env, tmp_path)
        t0 = time.monotonic()
        if delay is None:  # at once, before the interpreter has started: no file may appear
            pass
        else:
            while not _catches_sigterm(proc.pid) and time.monotonic() - t0 < 30:
                time.sleep(0.001)
            time.sleep(max(0.0, delay - (time.monotonic() - t0)))
        proc.send_signal(sig)
        try:
            out, _ = proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
            failures.append(f"#{i} at {delay} s: did not exit within 30 s")
            continue
        text = out.decode(errors="replace")
        if delay is not None and (proc.returncode != 0 or "Traceback" in text):
            failures.append(f"#{i} at {delay:.2f} s: exit {proc.returncode}\n{text[-1500:]}")
    failures += _check_folder(bag_dir)
    assert not failures, "\n".join(failures)

"""rosbag2-layout MCAP bags: BagWriter, readers, repair after SIGKILL, thread safety, CLI."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from nav_msgs.msg import Path as PathMsg
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader, AnyReaderError
from std_msgs.msg import Bool, Float64, Float64MultiArray

from drillstring_sim.bag import (
    BagReadError,
    BagRepairError,
    BagWriteError,
    BagWriter,
    bag_info,
    decode_float64,
    format_bag_info,
    read_bag,
    read_float64,
    repair_bag,
)
from drillstring_sim.bag import cli as bag_cli
from drillstring_sim.bag.msgdefs import SEPARATOR, ros2msg_schema, type_hash

REPO_ROOT = Path(__file__).resolve().parents[1]
PERIOD_NS = 10_000_000  # 100 Hz log time

BEST_EFFORT_QOS = textwrap.dedent("""\
    - history: keep_last
      depth: 1
      reliability: best_effort
      durability: volatile
      deadline: {sec: 9223372036, nsec: 854775807}
      lifespan: {sec: 9223372036, nsec: 854775807}
      liveliness: automatic
      liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}
      avoid_ros_namespace_conventions: false
""")


def _path_msg(i: int) -> PathMsg:
    msg = PathMsg()
    msg.header.frame_id = "sea_level"
    msg.header.stamp.sec = i
    poses = []
    for k in range(4):
        pose = PoseStamped()
        pose.pose.position.z = -100.0 * k
        pose.pose.position.x = float(i)
        pose.pose.orientation.w = 1.0
        poses.append(pose)
    msg.poses = poses
    return msg


def _diag_msg(i: int) -> DiagnosticArray:
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name="sim", message=f"m{i}")
    status.values = [KeyValue(key="i", value=str(i))]
    return DiagnosticArray(status=[status])


def write_sample_bag(folder: Path, seconds: float = 3.0) -> dict[str, int]:
    """A bag with five types; returns the expected message count per topic."""
    n = round(seconds * 1e9 / PERIOD_NS)
    counts = {
        "/wob": 0,
        "/bit/stick": 0,
        "/profile": 0,
        "/applied": 0,
        "/diagnostics": 0,
        "/never": 0,
    }
    # chunks by log time only: the same chunks (and bytes) on a slow machine, which the damage
    # tests of test_bag_integrity.py rely on
    with BagWriter(folder, chunk_duration_s=1.0, chunk_wall_s=math.inf) as w:
        w.add_topic("/wob", "std_msgs/msg/Float64")
        w.add_topic("/bit/stick", "std_msgs/msg/Bool", BEST_EFFORT_QOS)
        w.add_topic("/profile", "nav_msgs/msg/Path")
        w.add_topic("/applied", "std_msgs/msg/Float64MultiArray")
        w.add_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray")
        w.add_topic("/never", "std_msgs/msg/Float64")
        for i in range(n):
            t = i * PERIOD_NS
            w.write("/wob", t, serialize_message(Float64(data=float(i))))
            w.write("/bit/stick", t, serialize_message(Bool(data=i % 3 == 0)))
            w.write("/applied", t, serialize_message(Float64MultiArray(data=[t * 1e-9, 1.0])))
            counts["/wob"] += 1
            counts["/bit/stick"] += 1
            counts["/applied"] += 1
            if i % 10 == 0:
                w.write("/profile", t, serialize_message(_path_msg(i)))
                counts["/profile"] += 1
            if i % 100 == 0:
                w.write("/diagnostics", t, serialize_message(_diag_msg(i)))
                counts["/diagnostics"] += 1
    return counts


@pytest.fixture(scope="module")
def sample_bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, int]]:
    folder = tmp_path_factory.mktemp("bags") / "sample"
    return folder, write_sample_bag(folder)


TYPES = {
    "/wob": "std_msgs/msg/Float64",
    "/bit/stick": "std_msgs/msg/Bool",
    "/profile": "nav_msgs/msg/Path",
    "/applied": "std_msgs/msg/Float64MultiArray",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/never": "std_msgs/msg/Float64",
}


def test_layout_files(sample_bag: tuple[Path, dict[str, int]]) -> None:
    folder, _ = sample_bag
    assert sorted(p.name for p in folder.iterdir()) == ["metadata.yaml", "sample_0.mcap"]


def test_rosbags_reads_every_topic(sample_bag: tuple[Path, dict[str, int]]) -> None:
    folder, counts = sample_bag
    with AnyReader([folder]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {t: c.msgtype for t, c in conns.items()} == TYPES
        assert {t: c.msgcount for t, c in conns.items()} == counts
        seen = {t: 0 for t in counts}
        last_wob = -1.0
        for conn, t_ns, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            seen[conn.topic] += 1
            if conn.topic == "/wob":
                assert msg.data == t_ns / PERIOD_NS
                last_wob = msg.data
            if conn.topic == "/profile":
                assert msg.header.frame_id == "sea_level"
                assert [p.pose.position.z for p in msg.poses] == [0.0, -100.0, -200.0, -300.0]
            if conn.topic == "/diagnostics":
                assert msg.status[0].values[0].key == "i"
        assert seen == counts
        assert last_wob == counts["/wob"] - 1
        # QoS survives the trip through metadata
        qos = conns["/bit/stick"].ext.offered_qos_profiles[0]
        assert qos.depth == 1
        assert qos.reliability.name == "BEST_EFFORT"
        assert conns["/profile"].digest == type_hash("nav_msgs/msg/Path")


def test_rosbags_reads_bare_mcap(sample_bag: tuple[Path, dict[str, int]]) -> None:
    folder, counts = sample_bag
    with AnyReader([folder / "sample_0.mcap"]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts


def test_mcap_ros2_support_decodes(sample_bag: tuple[Path, dict[str, int]]) -> None:
    from mcap_ros2.reader import read_ros2_messages

    folder, counts = sample_bag
    seen = {t: 0 for t in counts}
    for item in read_ros2_messages(str(folder / "sample_0.mcap")):
        seen[item.channel.topic] += 1
        if item.channel.topic == "/profile":
            assert len(item.ros_msg.poses) == 4
    assert seen == counts


def test_mcap_records_follow_rosbag2(sample_bag: tuple[Path, dict[str, int]]) -> None:
    folder, counts = sample_bag
    with (folder / "sample_0.mcap").open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == set(TYPES.values())
        path_schema = schemas["nav_msgs/msg/Path"]
        assert path_schema.encoding == "ros2msg"
        text = path_schema.data.decode()
        assert text == ros2msg_schema("nav_msgs/msg/Path")
        assert text.startswith(path_msg_text())
        # nested types depth first, each level alphabetical, each once (as rosbag2 does)
        nested = [
            "geometry_msgs/PoseStamped",
            "geometry_msgs/Pose",
            "geometry_msgs/Point",
            "geometry_msgs/Quaternion",
            "std_msgs/Header",
            "builtin_interfaces/Time",
        ]
        assert [ln[5:] for ln in text.splitlines() if ln.startswith("MSG: ")] == nested
        for name in nested:
            assert f"\n{SEPARATOR}\nMSG: {name}\n" in text
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
            assert isinstance(yaml.safe_load(channel.metadata["offered_qos_profiles"]), list)
        metas = list(reader.iter_metadata())
        assert [m.name for m in metas] == ["rosbag2"]
        inner = yaml.safe_load(metas[0].metadata["serialized_metadata"])
        assert inner["message_count"] == sum(counts.values())
        # chunks close about every second of log time: 3 s -> 3 chunks, each spanning <= 1 s
        spans = [(c.message_end_time - c.message_start_time) for c in summary.chunk_indexes]
        assert 3 <= len(spans) <= 4
        assert max(spans) <= 1_000_000_000


def path_msg_text() -> str:
    from drillstring_sim.bag.msgdefs import msg_text

    return msg_text("nav_msgs/msg/Path")


def test_metadata_yaml_fields(sample_bag: tuple[Path, dict[str, int]]) -> None:
    folder, counts = sample_bag
    data = yaml.safe_load((folder / "metadata.yaml").read_text())
    info = data["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["ros_distro"] == "jazzy"
    n = round(3.0 * 1e9 / PERIOD_NS)
    assert info["duration"]["nanoseconds"] == (n - 1) * PERIOD_NS
    assert info["starting_time"]["nanoseconds_since_epoch"] == 0
    assert info["message_count"] == sum(counts.values())
    assert info["relative_file_paths"] == ["sample_0.mcap"]
    assert info["files"][0]["path"] == "sample_0.mcap"
    assert info["files"][0]["message_count"] == sum(counts.values())
    assert info["compression_format"] == "" and info["compression_mode"] == ""
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert {k: v["message_count"] for k, v in topics.items()} == counts
    for name, entry in topics.items():
        meta = entry["topic_metadata"]
        assert meta["type"] == TYPES[name]
        assert meta["serialization_format"] == "cdr"
        assert meta["type_description_hash"] == type_hash(TYPES[name])
        assert meta["type_description_hash"].startswith("RIHS01_")
        profiles = meta["offered_qos_profiles"]
        assert isinstance(profiles, list) and profiles[0]["history"] == "keep_last"
    assert topics["/bit/stick"]["topic_metadata"]["offered_qos_profiles"][0]["depth"] == 1


def test_read_bag_and_float64(sample_bag: tuple[Path, dict[str, int]]) -> None:
    folder, counts = sample_bag
    series = read_bag(folder)
    assert {t: len(s) for t, s in series.items()} == counts
    wob = series["/wob"]
    assert wob.msg_type == "std_msgs/msg/Float64"
    assert wob.t_ns.dtype == np.int64
    np.testing.assert_array_equal(wob.values(), np.arange(counts["/wob"], dtype=float))
    np.testing.assert_allclose(wob.t_s, np.arange(counts["/wob"]) * 0.01)
    assert series["/profile"].messages[1].poses[0].pose.position.x == 10.0
    with pytest.raises(BagReadError, match="no field 'nope'"):
        wob.values("nope")
    fast = read_float64(folder)
    assert set(fast) == {"/wob", "/never"}  # the Float64 topics only
    t_ns, values = fast["/wob"]
    np.testing.assert_array_equal(t_ns, wob.t_ns)
    np.testing.assert_array_equal(values, wob.values())
    assert fast["/never"][1].size == 0
    only = read_bag(folder, topics=["/bit/stick"])
    assert list(only) == ["/bit/stick"]
    with pytest.raises(BagReadError, match="no topics"):
        read_bag(folder, topics=["/absent"])
    with pytest.raises(BagReadError, match="not Float64"):
        read_float64(folder, topics=["/bit/stick"])


def test_decode_float64_endianness() -> None:
    little = serialize_message(Float64(data=-2.5))
    big = b"\x00\x00\x00\x00" + np.array([7.25], dtype=">f8").tobytes()
    np.testing.assert_array_equal(decode_float64([little, big]), [-2.5, 7.25])
    with pytest.raises(BagReadError, match="12-byte"):
        decode_float64([little[:-1]])


def test_bag_info_and_cli(
    sample_bag: tuple[Path, dict[str, int]], capsys: pytest.CaptureFixture[str]
) -> None:
    folder, counts = sample_bag
    info = bag_info(folder)
    assert info.message_count == sum(counts.values())
    assert {t.name: t.message_count for t in info.topics} == counts
    assert info.duration_ns == (round(3.0 * 1e9 / PERIOD_NS) - 1) * PERIOD_NS
    text = format_bag_info(info)
    assert "Duration:          2.990000000s" in text
    assert f"Messages:          {sum(counts.values())}" in text
    assert bag_cli.main(["info", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "Topic: /profile" in out and f"Count: {counts['/profile']}" in out
    assert "Type: nav_msgs/msg/Path" in out
    assert bag_cli.main(["info", str(folder / "missing")]) == 1
    assert "does not exist" in capsys.readouterr().err


def test_writer_rejects_bad_input(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "b") as w:
        with pytest.raises(BagWriteError, match="fully qualified"):
            w.add_topic("wob", "std_msgs/msg/Float64")
        with pytest.raises(BagWriteError, match="not of the form"):
            w.add_topic("/wob", "Float64")
        with pytest.raises(BagWriteError, match="NoSuchType"):
            w.add_topic("/wob", "std_msgs/msg/NoSuchType")
        with pytest.raises(BagWriteError, match="list of profile mappings"):
            w.add_topic("/wob", "std_msgs/msg/Float64", "history: keep_last")
        cid = w.add_topic("/wob", "std_msgs/msg/Float64")
        assert w.add_topic("/wob", "std_msgs/msg/Float64") == cid
        with pytest.raises(BagWriteError, match="already added with type"):
            w.add_topic("/wob", "std_msgs/msg/Bool")
        with pytest.raises(BagWriteError, match="was not added"):
            w.write("/other", 0, b"")
        with pytest.raises(BagWriteError, match="negative"):
            w.write("/wob", -1, serialize_message(Float64()))
        w.write("/wob", 5, serialize_message(Float64(data=1.0)))
    with pytest.raises(BagWriteError, match="already closed"):
        w.write("/wob", 6, serialize_message(Float64()))
    w.close()  # a second close does nothing
    with pytest.raises(BagWriteError, match="already holds"):
        BagWriter(tmp_path / "b")
    with pytest.raises(BagWriteError, match="compression"):
        BagWriter(tmp_path / "c", compression="brotli")
    with pytest.raises(BagWriteError, match="chunk_duration_s"):
        BagWriter(tmp_path / "d", chunk_duration_s=0.0)


def test_compression_options_read_back(tmp_path: Path) -> None:
    for comp in ("none", "lz4", "zstd"):
        with BagWriter(tmp_path / comp, compression=comp) as w:
            w.add_topic("/x", "std_msgs/msg/Float64")
            for i in range(50):
                w.write("/x", i * PERIOD_NS, serialize_message(Float64(data=i * 0.5)))
        with AnyReader([tmp_path / comp]) as reader:
            values = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()]
        assert values == [i * 0.5 for i in range(50)]


def test_thread_safe_write(tmp_path: Path) -> None:
    n_threads, n_each = 6, 1500
    errors: list[BaseException] = []
    with BagWriter(tmp_path / "mt", chunk_duration_s=0.2) as w:
        for k in range(n_threads):
            w.add_topic(f"/t{k}", "std_msgs/msg/Float64")
        w.add_topic("/shared", "std_msgs/msg/Float64")
        start = threading.Barrier(n_threads)

        def worker(k: int) -> None:
            try:
                start.wait()
                for i in range(n_each):
                    t = i * PERIOD_NS
                    w.write(f"/t{k}", t, serialize_message(Float64(data=float(i))))
                    w.write("/shared", t, serialize_message(Float64(data=float(k))))
            except BaseException as exc:  # collected for the assertion below
                errors.append(exc)

        threads = [threading.Thread(target=worker, args=(k,)) for k in range(n_threads)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    assert not errors
    fast = read_float64(tmp_path / "mt")
    for k in range(n_threads):
        np.testing.assert_array_equal(fast[f"/t{k}"][1], np.arange(n_each, dtype=float))
    shared = fast["/shared"][1]
    assert shared.size == n_threads * n_each
    assert np.bincount(shared.astype(int)).tolist() == [n_each] * n_threads
    with AnyReader([tmp_path / "mt"]) as reader:
        assert sum(c.msgcount for c in reader.connections) == 2 * n_threads * n_each


KILL_CHILD = textwrap.dedent("""\
    import sys
    from pathlib import Path
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64
    from nav_msgs.msg import Path as PathMsg
    from drillstring_sim.bag import BagWriter

    w = BagWriter(Path(sys.argv[1]), chunk_duration_s=1.0)
    w.add_topic("/wob", "std_msgs/msg/Float64")
    w.add_topic("/profile", "nav_msgs/msg/Path")
    w.add_topic("/torque", "std_msgs/msg/Float64")
    i = 0
    while True:
        t = i * 10_000_000
        w.write("/wob", t, serialize_message(Float64(data=float(i))))
        w.write("/torque", t, serialize_message(Float64(data=-float(i))))
        if i % 10 == 0:
            w.write("/profile", t, serialize_message(PathMsg()))
        if i % 50 == 0:
            print(i, flush=True)
        i += 1
""")


def test_sigkill_then_repair(tmp_path: Path) -> None:
    folder = tmp_path / "killed"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH")) if p)
    proc = subprocess.Popen(
        [sys.executable, "-c", KILL_CHILD, str(folder)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    last_printed = -1
    deadline = time.monotonic() + 60.0
    try:
        assert proc.stdout is not None
        while last_printed < 450 and time.monotonic() < deadline:  # 4.5 s of log time
            line = proc.stdout.readline()
            if not line:
                break
            last_printed = int(line)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    assert last_printed >= 450, proc.stderr.read() if proc.stderr else ""
    assert proc.returncode == -signal.SIGKILL

    mcap_file = folder / "killed_0.mcap"
    assert mcap_file.is_file() and not (folder / "metadata.yaml").exists()
    # plain readers reject the unfinished bag
    with pytest.raises(FileNotFoundError, match="metadata"):
        with AnyReader([folder]):
            pass
    with pytest.raises(AnyReaderError, match="magic"):
        with AnyReader([mcap_file]):
            pass
    with pytest.raises(BagReadError, match="repair"):
        read_bag(folder)

    report = repair_bag(folder)
    assert not report.already_valid
    assert report.backup_path == folder / "killed_0.mcap.broken"
    assert report.backup_path.is_file()
    assert (folder / "metadata.yaml").is_file()
    assert report.chunks_recovered >= 4

    with AnyReader([folder]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        wob = [
            reader.deserialize(raw, c.msgtype).data
            for c, _, raw in reader.messages()
            if c.topic == "/wob"
        ]
    assert counts == report.messages_per_topic
    # the messages of one log time stay in one chunk: no period is recovered in part
    assert counts["/torque"] == counts["/wob"]
    # every recovered message, contiguous from the start; at most about one second lost
    assert wob == [float(i) for i in range(len(wob))]
    assert len(wob) - 1 >= last_printed - 101
    assert counts["/profile"] >= (last_printed - 101) // 10
    assert report.last_ns is not None and report.last_ns >= (last_printed - 101) * PERIOD_NS

    # running it again finds a finished bag and changes nothing
    again = repair_bag(folder)
    assert again.already_valid and not again.metadata_written
    assert again.messages_per_topic == report.messages_per_topic


def test_repair_writes_missing_metadata_only(tmp_path: Path) -> None:
    folder = tmp_path / "nometa"
    counts = write_sample_bag(folder, seconds=1.0)
    (folder / "metadata.yaml").unlink()
    report = repair_bag(folder)
    assert report.already_valid and report.metadata_written
    assert report.messages_per_topic == counts
    with AnyReader([folder]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == counts
        stick = next(c for c in reader.connections if c.topic == "/bit/stick")
        assert stick.ext.offered_qos_profiles[0].depth == 1


def test_repair_errors_and_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(BagRepairError, match="does not exist"):
        repair_bag(tmp_path / "absent")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BagRepairError, match=r"no \.mcap file"):
        repair_bag(empty)
    # a file that ends inside its first chunk holds nothing recoverable
    torn = tmp_path / "torn"
    write_sample_bag(torn, seconds=0.5)
    data = (torn / "torn_0.mcap").read_bytes()
    (torn / "metadata.yaml").unlink()
    (torn / "torn_0.mcap").write_bytes(data[: len(data) // 3])
    assert bag_cli.main(["repair", str(torn)]) == 1
    assert "no complete chunk" in capsys.readouterr().err
    ok = tmp_path / "ok"
    write_sample_bag(ok, seconds=0.5)
    assert bag_cli.main(["repair", str(ok)]) == 0
    assert "already a finished MCAP file" in capsys.readouterr().out


def _chunks_on_disk(path: Path) -> int:
    """Complete chunks in a file that is still being written (no footer yet)."""
    from mcap.exceptions import McapError
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    count = 0
    with path.open("rb") as stream:
        try:
            for record in StreamReader(stream, emit_chunks=True).records:
                count += isinstance(record, Chunk)
        except McapError:  # end of the unfinished file
            pass
    return count


def test_chunks_close_on_log_time_and_wall_time(tmp_path: Path) -> None:
    data = serialize_message(Float64(data=1.0))
    # log time: a chunk is on disk as soon as a message is 1 s of log time after its first
    w = BagWriter(tmp_path / "log", chunk_duration_s=1.0)
    w.add_topic("/x", "std_msgs/msg/Float64")
    for i in range(100):
        w.write("/x", i * PERIOD_NS, data)
    assert _chunks_on_disk(w.mcap_path) == 0
    w.write("/x", 100 * PERIOD_NS, data)
    assert _chunks_on_disk(w.mcap_path) == 1
    w.close()
    # wall time: a slow writer (log time barely moving) still hands its chunk to the OS
    w = BagWriter(tmp_path / "wall", chunk_duration_s=0.3)
    w.add_topic("/x", "std_msgs/msg/Float64")
    w.write("/x", 0, data)
    time.sleep(0.35)
    assert _chunks_on_disk(w.mcap_path) == 0
    w.write("/x", 1, data)
    assert _chunks_on_disk(w.mcap_path) == 1
    w.close()


def test_deferred_chunk_waits_for_write_pending(tmp_path: Path) -> None:
    """defer_chunk_writes (the node's recorder): the write that closes a chunk only sets it
    aside; write_pending() compresses and writes it; the next close, flush and close write a
    waiting chunk first, so the file keeps log-time order and loses nothing."""
    data = [serialize_message(Float64(data=float(i))) for i in range(400)]
    w = BagWriter(tmp_path / "bag", chunk_duration_s=1.0, defer_chunk_writes=True)
    w.add_topic("/x", "std_msgs/msg/Float64")
    for i in range(101):  # message 100 is 1 s after message 0: the chunk closes
        w.write("/x", i * PERIOD_NS, data[i])
    assert w.chunk_waiting and _chunks_on_disk(w.mcap_path) == 0
    assert w.write_pending() and not w.chunk_waiting
    assert _chunks_on_disk(w.mcap_path) == 1
    assert not w.write_pending()  # nothing waits
    for i in range(101, 301):  # two more closes without write_pending: one waits at most
        w.write("/x", i * PERIOD_NS, data[i])
    assert w.chunk_waiting and _chunks_on_disk(w.mcap_path) == 2
    w.flush()  # the waiting chunk, then the open one
    assert not w.chunk_waiting and _chunks_on_disk(w.mcap_path) == 4
    for i in range(301, 400):
        w.write("/x", i * PERIOD_NS, data[i])
    w.close()
    t, x = read_float64(tmp_path / "bag", ["/x"])["/x"]
    assert x.tolist() == [float(i) for i in range(400)]
    assert np.all(np.diff(t) > 0)


def test_message_index_bytes_match_mcap(tmp_path: Path) -> None:
    """The writer's MessageIndex records (one tobytes per channel) are the bytes mcap's own
    MessageIndex.write produces, for every channel of a chunk."""
    from array import array

    from mcap.data_stream import RecordBuilder
    from mcap.records import MessageIndex

    from drillstring_sim.bag.mcapfile import message_index_bytes

    rng = np.random.default_rng(3)
    for n in (0, 1, 7, 1000):
        pairs = [(int(t), int(o)) for t, o in rng.integers(0, 2**63, size=(n, 2))]
        flat = array("Q", [v for pair in pairs for v in pair])
        builder = RecordBuilder()
        MessageIndex(channel_id=n % 65536, records=pairs).write(builder)
        assert message_index_bytes(n % 65536, flat) == builder.end()


def test_open_chunk_writes_the_message_records_mcap_writes() -> None:
    """OpenChunk.add_message (one header pack) gives the bytes of mcap's Message.write, and
    the per-channel index of each message's offset; log times in any order."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import Message

    from drillstring_sim.bag.mcapfile import OpenChunk

    rng = np.random.default_rng(5)
    chunk, builder = OpenChunk(), RecordBuilder()
    expected_index: dict[int, list[int]] = {}
    for _ in range(300):
        cid = int(rng.integers(1, 5))
        log, pub = (int(x) for x in rng.integers(0, 2**62, size=2))
        data = rng.bytes(int(rng.integers(0, 400)))
        expected_index.setdefault(cid, []).extend((log, builder.count))
        Message(channel_id=cid, log_time=log, data=data, publish_time=pub, sequence=0).write(
            builder
        )
        chunk.add_message(cid, log, pub, bytearray(data) if cid == 2 else data)
    assert chunk.data() == builder.end()
    assert {c: list(e) for c, e in chunk.index.items()} == expected_index


def test_write_pending_in_a_thread_while_writing(tmp_path: Path) -> None:
    """The node's recorder compresses chunks in a thread of its own: write_pending() there,
    concurrent with write() and the chunk closes it meets, loses and repeats nothing, and the
    chunks stay in log-time order."""
    n = 6000
    data = [serialize_message(Float64(data=float(i))) for i in range(n)]
    w = BagWriter(tmp_path / "bag", chunk_duration_s=0.05, defer_chunk_writes=True)
    w.add_topic("/x", "std_msgs/msg/Float64")
    done = threading.Event()
    written: list[bool] = []

    def background() -> None:
        while not done.is_set():
            written.append(w.write_pending())

    thread = threading.Thread(target=background)
    thread.start()
    try:
        for i in range(n):
            w.write("/x", i * 1_000_000, data[i])
    finally:
        done.set()
        thread.join(timeout=30)
    w.close()
    assert any(written)  # the thread wrote chunks (the rest: the next close wrote them)
    t, x = read_float64(tmp_path / "bag", ["/x"])["/x"]
    assert x.tolist() == [float(i) for i in range(n)]
    assert np.all(np.diff(t) > 0)
    with (tmp_path / "bag" / "bag_0.mcap").open("rb") as stream:
        starts = [c.message_start_time for c in make_reader(stream).get_summary().chunk_indexes]
    assert starts == sorted(starts) and len(starts) == n // 50


def test_write_pending_drops_a_chunk_written_meanwhile(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """write_pending() compresses outside the lock: when flush() (or the next close, close,
    abort) writes the waiting chunk meanwhile, the thread's work is dropped (False), and the
    chunk is in the file once."""
    from drillstring_sim.bag import writer as writer_mod

    real = writer_mod.chunk_and_indexes
    entered, release = threading.Event(), threading.Event()

    def slow(chunk: Any, compression: str) -> Any:
        if threading.current_thread().name == "compress":
            entered.set()
            assert release.wait(10)
        return real(chunk, compression)

    monkeypatch.setattr(writer_mod, "chunk_and_indexes", slow)
    w = BagWriter(tmp_path / "bag", chunk_duration_s=1.0, defer_chunk_writes=True)
    w.add_topic("/x", "std_msgs/msg/Float64")
    for i in range(150):
        w.write("/x", i * PERIOD_NS, serialize_message(Float64(data=float(i))))
    assert w.chunk_waiting
    result: list[bool] = []
    thread = threading.Thread(target=lambda: result.append(w.write_pending()), name="compress")
    thread.start()
    assert entered.wait(10)
    w.write("/x", 150 * PERIOD_NS, serialize_message(Float64(data=150.0)))  # write() goes on
    w.flush()  # writes the waiting chunk (and the open one) itself
    release.set()
    thread.join(timeout=10)
    assert result == [False] and _chunks_on_disk(w.mcap_path) == 2
    w.close()
    assert not w.write_pending()  # after close: nothing, no error (a late background call)
    _, x = read_float64(tmp_path / "bag", ["/x"])["/x"]
    assert x.tolist() == [float(i) for i in range(151)]


def test_abort_hands_over_a_waiting_chunk(tmp_path: Path) -> None:
    """A write error while a closed chunk waits: abort() returns it with the open chunk, in
    file order, and finish_in_place recovers every message."""
    from drillstring_sim.bag.repair import finish_in_place

    w = BagWriter(tmp_path / "bag", chunk_duration_s=1.0, defer_chunk_writes=True)
    w.add_topic("/x", "std_msgs/msg/Float64")
    for i in range(150):
        w.write("/x", i * PERIOD_NS, serialize_message(Float64(data=float(i))))
    assert w.chunk_waiting
    pending = w.abort()
    report = finish_in_place(w.mcap_path, pending=pending)
    assert report.message_count == 150
    _, x = read_float64(tmp_path / "bag", ["/x"])["/x"]
    assert x.tolist() == [float(i) for i in range(150)]

"""Integrity of recorded bags: chunk CRCs on every read path, `bag info --check`, repair that
recovers every good chunk, refuses non-bags, swaps atomically and is idempotent."""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from test_bag import write_sample_bag

from drillstring_sim.bag import (
    BagCorruptError,
    BagReadError,
    BagRepairError,
    check_bag,
    finish_in_place,
    read_bag,
    read_float64,
    repair_bag,
)
from drillstring_sim.bag import cli as bag_cli
from drillstring_sim.bag.integrity import mapped, read_finished

HEADER_BYTES = 9 + 8 + 8 + 8 + 4 + 4 + len("zstd") + 8  # chunk record prefix + header fields


def _chunks(mcap: Path) -> list[tuple[int, int, int]]:
    """(offset, length, compressed size) of each chunk, from the summary."""
    with mapped(mcap) as buf:
        fin = read_finished(mcap, buf)
        return [
            (c.chunk_start_offset, c.chunk_length, c.compressed_size)
            for c in fin.summary.chunk_indexes
        ]


def _flip(path: Path, offset: int, mask: int = 0x5A) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= mask
    path.write_bytes(bytes(data))


@pytest.fixture
def bag(tmp_path: Path) -> tuple[Path, dict[str, int]]:
    folder = tmp_path / "rec"
    counts = write_sample_bag(folder, seconds=5.0)
    return folder, counts


def _wob(folder: Path) -> np.ndarray:
    return read_float64(folder, ["/wob"])["/wob"][1]


def test_good_bag_checks_ok(
    bag: tuple[Path, dict[str, int]], capsys: pytest.CaptureFixture
) -> None:
    folder, counts = bag
    report = check_bag(folder)
    assert report.ok, report.format()
    assert report.message_count == sum(counts.values())
    assert bag_cli.main(["info", "--check", str(folder)]) == 0
    assert "check: OK" in capsys.readouterr().out
    # repair of a bag that passes every check changes nothing (idempotent)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    report = repair_bag(folder)
    assert report.already_valid and not report.metadata_written
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_flipped_byte_in_a_chunk_is_detected_everywhere_and_repaired(
    bag: tuple[Path, dict[str, int]], capsys: pytest.CaptureFixture
) -> None:
    folder, counts = bag
    mcap = folder / "rec_0.mcap"
    chunks = _chunks(mcap)
    assert len(chunks) >= 5
    offset, _, size = chunks[2]
    _flip(mcap, offset + HEADER_BYTES + size // 2)
    # every read path refuses it with the chunk and its time range
    for reader in (read_bag, read_float64):
        with pytest.raises(BagCorruptError, match=r"chunk 3 of \d+ \(byte \d+, log time 2\.000 s"):
            reader(folder)
    assert bag_cli.main(["info", str(folder)]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "corrupt chunk 3" in err
    assert bag_cli.main(["info", "--check", str(folder)]) == 1
    out = capsys.readouterr().out
    assert "corrupt chunk 3" in out and "check: FAILED" in out

    report = repair_bag(folder)
    assert not report.already_valid
    assert report.chunks_recovered == len(chunks) - 1
    assert len(report.dropped) == 1 and "2.000 s" in report.dropped[0]
    assert report.messages_lost == sum(counts.values()) - report.message_count > 0
    assert report.backup_path == folder / "rec_0.mcap.broken"
    assert check_bag(folder).ok
    wob = _wob(folder)
    # every message of the good chunks, before and after the bad one
    expected = [float(i) for i in range(500) if not 200 <= i < 300]
    assert wob.tolist() == expected
    with AnyReader([folder]) as reader:
        assert sum(c.msgcount for c in reader.connections) == report.message_count
    # a second repair finds a good bag
    assert repair_bag(folder).already_valid


def test_corrupt_zstd_frame_is_one_line_not_a_traceback(
    bag: tuple[Path, dict[str, int]], capsys: pytest.CaptureFixture
) -> None:
    folder, _ = bag
    mcap = folder / "rec_0.mcap"
    offset, _, _ = _chunks(mcap)[1]
    _flip(mcap, offset + HEADER_BYTES, 0xFF)  # the zstd frame magic
    with pytest.raises(BagCorruptError, match="cannot decompress"):
        read_bag(folder)
    from drillstring_sim.analysis.cli import _run_analyze
    from drillstring_sim.cli import build_parser

    args = build_parser().parse_args(["analyze", str(folder), "--out", str(folder.parent / "a")])
    assert _run_analyze(args) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "chunk 2 of" in err


def test_damaged_summary_is_detected_and_rebuilt(bag: tuple[Path, dict[str, int]]) -> None:
    folder, counts = bag
    mcap = folder / "rec_0.mcap"
    with mapped(mcap) as buf:
        fin = read_finished(mcap, buf)
        start = fin.data_end
    _flip(mcap, start + 30)
    with pytest.raises(BagCorruptError, match="summary"):
        read_bag(folder)
    report = repair_bag(folder)
    assert report.messages_per_topic == counts
    assert check_bag(folder).ok


def test_truncated_file_with_a_bad_chunk_keeps_the_chunks_after_it(tmp_path: Path) -> None:
    folder = tmp_path / "cut"
    write_sample_bag(folder, seconds=6.0)
    mcap = folder / "cut_0.mcap"
    chunks = _chunks(mcap)
    (folder / "metadata.yaml").unlink()
    # cut inside the last chunk (writer killed) and damage the second one
    offset, length, _ = chunks[-1]
    data = mcap.read_bytes()[: offset + length // 2]
    mcap.write_bytes(data)
    _flip(mcap, chunks[1][0] + HEADER_BYTES + chunks[1][2] // 3)
    with pytest.raises(BagReadError, match="not a finished MCAP"):
        read_bag(folder)
    report = repair_bag(folder)
    assert report.chunks_recovered == len(chunks) - 2
    assert len(report.dropped) == 1 and report.stop_reason
    wob = _wob(folder)
    assert wob.tolist() == [float(i) for i in range(500) if not 100 <= i < 200]


def test_damaged_chunk_length_is_passed_by_resync(tmp_path: Path) -> None:
    folder = tmp_path / "len"
    write_sample_bag(folder, seconds=4.0)
    mcap = folder / "len_0.mcap"
    chunks = _chunks(mcap)
    offset = chunks[1][0]
    data = bytearray(mcap.read_bytes())
    data[offset + 1 : offset + 9] = struct.pack("<Q", 2**40)  # the chunk's record length
    mcap.write_bytes(bytes(data))
    report = repair_bag(folder)
    assert report.chunks_recovered == len(chunks) - 1
    assert _wob(folder).tolist() == [float(i) for i in range(400) if not 100 <= i < 200]


def test_repair_refuses_what_is_not_a_bag(tmp_path: Path) -> None:
    cfg = tmp_path / "cfg"
    cfg.mkdir()
    good = cfg / "good.yaml"
    good.write_text("a: 1\n")
    with pytest.raises(BagRepairError, match="not a bag"):
        repair_bag(good)
    assert good.read_text() == "a: 1\n" and sorted(p.name for p in cfg.iterdir()) == ["good.yaml"]
    fake = cfg / "x_0.mcap"
    fake.write_text("not mcap")
    with pytest.raises(BagRepairError, match="no MCAP magic"):
        repair_bag(fake)
    assert fake.read_text() == "not mcap"
    assert bag_cli.main(["repair", str(good)]) == 1


def test_failed_repair_changes_nothing(tmp_path: Path) -> None:
    folder = tmp_path / "tiny"
    write_sample_bag(folder, seconds=0.5)
    mcap = folder / "tiny_0.mcap"
    (folder / "metadata.yaml").unlink()
    mcap.write_bytes(mcap.read_bytes()[:200])  # nothing complete
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    with pytest.raises(BagRepairError, match="nothing was changed"):
        repair_bag(folder)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_repair_from_broken_beside_an_empty_leftover(tmp_path: Path) -> None:
    """An old failed repair left a 0-byte .mcap beside the .broken: repair uses the .broken."""
    folder = tmp_path / "left"
    counts = write_sample_bag(folder, seconds=2.0)
    mcap = folder / "left_0.mcap"
    shutil.move(mcap, folder / "left_0.mcap.broken")
    (folder / "metadata.yaml").unlink()
    mcap.write_bytes(b"")
    report = repair_bag(folder)
    assert report.messages_per_topic == counts
    assert check_bag(folder).ok
    assert repair_bag(folder).already_valid


def test_finish_in_place_after_truncation(tmp_path: Path) -> None:
    folder = tmp_path / "inplace"
    write_sample_bag(folder, seconds=3.0)
    mcap = folder / "inplace_0.mcap"
    chunks = _chunks(mcap)
    (folder / "metadata.yaml").unlink()
    offset, length, _ = chunks[-1]
    mcap.write_bytes(mcap.read_bytes()[: offset + length - 5])
    report = finish_in_place(mcap)
    assert report.in_place and report.chunks_recovered == len(chunks) - 1
    assert check_bag(folder).ok, check_bag(folder).format()
    assert _wob(folder).tolist() == [float(i) for i in range(200)]
    with AnyReader([folder]) as reader:
        assert sum(c.msgcount for c in reader.connections) == report.message_count


def _bad_bags(tmp_path: Path) -> dict[str, Path]:
    """A corrupt-chunk bag, an unfinished (killed) bag, an empty folder and a .broken path."""
    corrupt = tmp_path / "corrupt"
    write_sample_bag(corrupt, seconds=3.0)
    offset, _, size = _chunks(corrupt / "corrupt_0.mcap")[1]
    _flip(corrupt / "corrupt_0.mcap", offset + HEADER_BYTES + size // 2)
    killed = tmp_path / "killed"
    write_sample_bag(killed, seconds=3.0)
    data = (killed / "killed_0.mcap").read_bytes()
    (killed / "killed_0.mcap").write_bytes(data[: len(data) * 2 // 3])
    (killed / "metadata.yaml").unlink()
    empty = tmp_path / "empty"
    empty.mkdir()
    broken = tmp_path / "b" / "b_0.mcap.broken"
    broken.parent.mkdir()
    broken.write_bytes(data)
    return {"corrupt": corrupt, "killed": killed, "empty": empty, "broken": broken}


@pytest.mark.parametrize("command", ["analyze", "resim", "bag info"])
def test_read_commands_print_one_line_on_a_bad_bag(
    tmp_path: Path, capsys: pytest.CaptureFixture, command: str
) -> None:
    from drillstring_sim.cli import main

    for name, bag in _bad_bags(tmp_path).items():
        argv = [*command.split(), str(bag)]
        if command == "analyze":
            argv += ["--out", str(tmp_path / f"out_{name}")]
        rc = main(argv)
        err = capsys.readouterr().err.strip()
        assert rc != 0, (command, name)
        assert len(err.splitlines()) == 1 and "Traceback" not in err, (command, name, err)


def test_replay_prints_one_line_on_a_corrupt_bag(tmp_path: Path) -> None:
    import os
    import subprocess
    import sys

    bags = _bad_bags(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    for name in ("corrupt", "killed"):
        res = subprocess.run(
            [sys.executable, "-m", "drillstring_sim.cli", "replay", str(bags[name])],
            capture_output=True,
            text=True,
            env=env,
            timeout=60,
        )
        assert res.returncode == 2, res.stderr
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
        assert ("corrupt chunk 2" if name == "corrupt" else "bag repair") in lines[0]


def test_finish_in_place_drops_pending_chunks_that_leave_no_room_for_the_summary(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A write error's pending chunks fit on the disk but then the summary does not: the bag is
    finished without them (every record written before the error) instead of left unfinished.
    (On a 2 MiB tmpfs at 1 kHz the pending 1 s chunk, ~0.5 MB, did just that.)"""
    from collections import namedtuple

    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from drillstring_sim.bag import repair
    from drillstring_sim.bag.writer import BagWriter

    writer = BagWriter(tmp_path / "bag", chunk_duration_s=0.05)
    writer.add_topic("/x", "std_msgs/msg/Float64")
    for i in range(400):  # 0.4 s of log time: about 8 chunks on disk
        writer.write("/x", i * 1_000_000, serialize_message(Float64(data=float(i))))
    writer.flush()
    on_disk = writer.message_count
    for i in range(400, 430):  # the open chunk, handed over by abort()
        writer.write("/x", i * 1_000_000, serialize_message(Float64(data=float(i))))
    pending = writer.abort()
    assert pending
    with mapped(writer.mcap_path) as buf:
        without = repair._finish_plan(writer.mcap_path, repair.scan(buf))
    real = shutil.disk_usage
    usage = namedtuple("usage", "total used free")
    # room for the summary of the records on disk, not for that and the pending ones
    monkeypatch.setattr(
        repair.shutil, "disk_usage", lambda p: usage(real(p).total, real(p).used, without[4])
    )
    report = finish_in_place(writer.mcap_path, pending=pending)
    monkeypatch.undo()
    assert report.message_count == on_disk
    assert check_bag(tmp_path / "bag").ok
    _, x = read_float64(tmp_path / "bag", ["/x"])["/x"]
    assert x.tolist() == [float(i) for i in range(on_disk)]

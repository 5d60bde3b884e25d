"""``drillstring-sim run``: short runs of the real model on a coarse mesh, bag + summary.json."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from drillstring_sim import runner, topics
from drillstring_sim.bag import read_bag, read_float64

REPO_ROOT = Path(__file__).resolve().parents[1]
COARSE = ["--set", "numerics.element_length_m=50"]
CONFIG = "default"
DURATION_S = 2.0

SUMMARY_KEYS = {
    "duration_s",
    "dt_s",
    "dofs",
    "wall_s",
    "real_time_factor",
    "wob_n",
    "wob_peaks",
    "bit_speed_rad_s",
    "stick_fraction",
    "bit_bounce_events",
    "reverse_rotation_events",
    "stroke_m",
    "top_displacement_m",
    "lateral_mid_seawater_m",
    "config",
    "overrides",
    "hook_load_static_n",
    "version",
}


def _run(argv: list[str]) -> int:
    return runner.main(argv)


@pytest.fixture(scope="module")
def coarse_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("runs") / "coarse"
    code = _run(
        [CONFIG, "--duration", str(DURATION_S), "--out", str(out), "--no-progress", *COARSE]
    )
    assert code == 0
    return out, json.loads((out / "summary.json").read_text())


def test_summary_has_every_key(coarse_run: tuple[Path, dict[str, Any]]) -> None:
    _out, summary = coarse_run
    assert SUMMARY_KEYS <= set(summary)
    assert summary["completed"] is True
    assert summary["duration_s"] == pytest.approx(DURATION_S)
    assert summary["overrides"] == ["numerics.element_length_m=50"]
    assert summary["config"] == CONFIG
    assert summary["version"].startswith("drillstring_sim ")
    assert summary["dofs"] > 0 and summary["dt_s"] > 0
    assert summary["wall_s"] > 0
    assert summary["real_time_factor"] == pytest.approx(summary["duration_s"] / summary["wall_s"])
    assert summary["hook_load_static_n"] > 0
    for key in ("wob_n", "bit_speed_rad_s"):
        stats = summary[key]
        assert stats["min"] <= stats["mean"] <= stats["max"]
    for key in ("stroke_m", "top_displacement_m", "lateral_mid_seawater_m"):
        assert summary[key]["min"] <= summary[key]["max"]
    assert 0.0 <= summary["stick_fraction"] <= 1.0
    assert summary["bit_bounce_events"] >= 0 and summary["reverse_rotation_events"] >= 0
    peaks = summary["wob_peaks"]
    assert 1 <= len(peaks) <= 5
    amps = [p["amp_n"] for p in peaks]
    assert amps == sorted(amps, reverse=True)
    assert all(p["freq_hz"] > 0 for p in peaks)


def test_bag_has_every_topic(coarse_run: tuple[Path, dict[str, Any]]) -> None:
    out, summary = coarse_run
    n = summary["n_outputs"]
    assert n == round(DURATION_S / summary["output_period_s"])
    expected = {spec.resolved(): spec.msg_type for spec in topics.TOPICS if spec.name != "/clock"}
    with AnyReader([out / "bag"]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert {t: c.msgtype for t, c in conns.items()} == expected
        counts = {t: c.msgcount for t, c in conns.items()}
        last: dict[str, int] = {}
        for conn, t_ns, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)  # every message decodes with rosbags
            last[conn.topic] = t_ns
    every_profile = round(1.0 / (topics.PROFILE_RATE_HZ * summary["output_period_s"]))
    every_diag = round(1.0 / (topics.DIAGNOSTICS_RATE_HZ * summary["output_period_s"]))
    for name, count in counts.items():
        if name == "/seawater/lateral_profile":
            assert count == n // every_profile
        elif name == "/diagnostics":
            assert count == n // every_diag
        else:
            assert count == n, name
    # log time is simulation time: the last output is at the run duration, the profile at
    # whole tenths of a second
    assert last["/wob"] == round(DURATION_S * 1e9)
    assert last["/seawater/lateral_profile"] == round(DURATION_S * 1e9)


def test_bag_values_match_summary(coarse_run: tuple[Path, dict[str, Any]]) -> None:
    out, summary = coarse_run
    fast = read_float64(out / "bag")
    wob = fast["/wob"][1]
    assert wob.mean() == pytest.approx(summary["wob_n"]["mean"], rel=1e-12)
    assert wob.max() == pytest.approx(summary["wob_n"]["max"], rel=1e-12)
    # REP-103 at the boundary: the topic is up positive, the summary keeps the model's z-down
    top = fast["/top/displacement"][1]
    assert top.max() == pytest.approx(-summary["top_displacement_m"]["min"], abs=1e-15)
    assert top.min() == pytest.approx(-summary["top_displacement_m"]["max"], abs=1e-15)
    stroke = fast["/compensator/stroke"][1]
    assert stroke.min() == pytest.approx(summary["stroke_m"]["min"], abs=1e-15)
    from drillstring_sim.analysis.spectrum import amplitude_spectrum, spectral_peaks

    freq, amp = amplitude_spectrum(wob, summary["output_period_s"])
    ref = spectral_peaks(freq, amp, n=5)
    assert [p["freq_hz"] for p in summary["wob_peaks"]] == [p["freq_hz"] for p in ref]
    series = read_bag(
        out / "bag", topics=["/seawater/lateral_profile", "/sim/applied_inputs", "/platform/heave"]
    )
    path = series["/seawater/lateral_profile"].messages[-1]
    assert path.header.frame_id == "sea_level"
    z = np.array([p.pose.position.z for p in path.poses])
    # REP-103 z up: the nodes run from sea level downwards
    assert np.all(z <= 0.0) and z.min() < 0.0 and np.all(np.diff(z) < 0.0)
    applied = topics.parse_applied_inputs(series["/sim/applied_inputs"].messages[-1])
    assert applied["t_s"] == pytest.approx(DURATION_S)
    heave = series["/platform/heave"].values()
    assert heave[-1] == pytest.approx(applied["heave_m"])


def test_no_profile(tmp_path: Path) -> None:
    out = tmp_path / "np"
    assert (
        _run(
            [
                CONFIG,
                "--duration",
                "0.2",
                "--out",
                str(out),
                "--no-profile",
                "--no-progress",
                *COARSE,
            ]
        )
        == 0
    )
    with AnyReader([out / "bag"]) as reader:
        names = {c.topic for c in reader.connections}
    assert "/seawater/lateral_profile" not in names
    assert "/wob" in names
    assert json.loads((out / "summary.json").read_text())["include_profile"] is False


def test_an_offline_run_drills_on_its_embedded_block_velocity(tmp_path: Path) -> None:
    """Issue 19: the embedded input path has a block velocity, so an offline run drills; the
    bag holds the drilling topics and the block joint."""
    from drillstring_sim.bag import read_bag

    out = tmp_path / "drill"
    drilling = [
        "--set",
        "bit_rock.penetration.model=detournay",
        "--set",
        "drawworks.enabled=true",
        "--set",
        "drawworks.block_velocity_m_s=-0.02",
        "--set",
        "top_drive.rotary_speed_rad_s=12",
    ]
    args = [CONFIG, "--duration", "3", "--out", str(out), "--no-progress", *COARSE, *drilling]
    assert _run(args) == 0
    bag = read_bag(out / "bag", ["/drilling/hole_depth", "/drilling/rop", "/joint_states"])
    hole = bag["/drilling/hole_depth"].values()
    assert hole[-1] > hole[0] and max(bag["/drilling/rop"].values()) > 0.0
    joints = bag["/joint_states"].messages
    assert joints[-1].name[4] == "block" and joints[-1].position[4] < joints[0].position[4]


def test_progress_bar_on_stderr(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _run([CONFIG, "--duration", "0.3", "--out", str(tmp_path / "pb"), *COARSE]) == 0
    err = capsys.readouterr().err
    assert "sim time" in err and "RTF" in err


def test_bad_config_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = _run([CONFIG, "--out", str(tmp_path / "x"), "--set", "numerics.dt_s=-1"])
    assert code == 2
    err = capsys.readouterr().err
    assert "numerics.dt_s" in err and "-1" in err
    assert not (tmp_path / "x").exists()
    assert _run([str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "y")]) == 2
    assert "missing.yaml" in capsys.readouterr().err


def test_bad_duration_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _run([CONFIG, "--duration", "0", "--out", str(tmp_path / "d"), *COARSE]) == 2
    assert "--duration" in capsys.readouterr().err
    assert _run([CONFIG, "--duration", "nan", "--out", str(tmp_path / "d"), *COARSE]) == 2


def _failing_model(fail_at: int, exc_factory: Any) -> Any:
    """The real Simulator, failing on its ``fail_at``-th advance."""
    from drillstring_sim import model

    real_api = runner._model_api

    class FailingSimulator(model.Simulator):
        calls = 0

        def advance(self, inputs: Any = None) -> Any:
            FailingSimulator.calls += 1
            if FailingSimulator.calls == fail_at:
                raise exc_factory(self.t_s)
            return super().advance(inputs)

    def api() -> Any:
        _, errors = real_api()
        return FailingSimulator, errors

    return api


def test_solver_error_exits_1_with_bag_closed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from drillstring_sim.model import SolverError

    monkeypatch.setattr(
        runner,
        "_model_api",
        _failing_model(31, lambda t: SolverError(f"Newton diverged at t = {t:.3f} s", t)),
    )
    out = tmp_path / "fail"
    code = _run([CONFIG, "--duration", "1", "--out", str(out), "--no-progress", *COARSE])
    assert code == 1
    err_lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert err_lines == ["drillstring-sim run: solver failed: Newton diverged at t = 0.300 s"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and "SolverError" in summary["error"]
    assert summary["n_outputs"] == 30
    with AnyReader([out / "bag"]) as reader:  # closed: metadata.yaml and footer present
        assert {c.topic: c.msgcount for c in reader.connections}["/wob"] == 30


def test_keyboard_interrupt_closes_bag(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupt(_t: float) -> BaseException:
        return KeyboardInterrupt()

    monkeypatch.setattr(runner, "_model_api", _failing_model(21, interrupt))
    out = tmp_path / "intr"
    code = _run([CONFIG, "--duration", "1", "--out", str(out), "--no-progress", *COARSE])
    assert code == 130
    assert "interrupted" in capsys.readouterr().err
    with AnyReader([out / "bag"]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections}["/wob"] == 20
    assert json.loads((out / "summary.json").read_text())["n_outputs"] == 20


def test_existing_run_folder_refused(
    coarse_run: tuple[Path, dict[str, Any]], capsys: pytest.CaptureFixture[str]
) -> None:
    out, _ = coarse_run
    assert _run([CONFIG, "--duration", "0.1", "--out", str(out), *COARSE]) == 2
    assert "already holds a run" in capsys.readouterr().err


def test_count_entries_and_default_out_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert runner.count_entries([]) == 0
    assert runner.count_entries([False, True, True, False, True]) == 2
    assert runner.count_entries([True, False, True]) == 2
    import datetime as dt

    monkeypatch.chdir(tmp_path)
    when = dt.datetime(2024, 5, 6, 7, 8, 9)
    first = runner.default_out_dir("cases/s3_1.yaml", when)
    assert first == Path("runs/s3_1-20240506-070809")
    first.mkdir(parents=True)
    assert runner.default_out_dir("cases/s3_1.yaml", when) == Path("runs/s3_1-20240506-070809-1")
    assert runner.default_out_dir(None, when).name.startswith("default-")


def _subprocess_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH")) if p)
    return env


def test_cli_process_exit_code_for_bad_config(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("numerics: {dt_s: fast}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "drillstring_sim.runner", str(bad), "--out", str(tmp_path / "o")],
        env=_subprocess_env(),
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert "numerics.dt_s" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_sigterm_finalises_bag(tmp_path: Path) -> None:
    out = tmp_path / "term"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "drillstring_sim.runner",
            CONFIG,
            "--duration",
            "600",
            "--out",
            str(out),
            "--no-progress",
            *COARSE,
        ],
        env=_subprocess_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO_ROOT,
    )
    try:
        deadline = time.monotonic() + 120.0
        while not (out / "bag" / "bag_0.mcap").exists() and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()[1]
            time.sleep(0.1)
        time.sleep(1.5)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and summary["n_outputs"] > 0
    with AnyReader([out / "bag"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/wob"] == summary["n_outputs"]


def test_summarize_counts_events_from_flags() -> None:
    rec = runner._Record()
    flags = [  # (stick, bounce, reverse)
        (True, False, True),
        (True, False, False),
        (True, False, True),  # stick: round-off
        (False, False, False),
        (False, True, True),
        (False, True, True),
        (False, False, False),
        (False, False, True),
        (False, True, False),
    ]
    for k, (stick, bounce, reverse) in enumerate(flags):
        rec.add(
            SimpleNamespace(
                t_s=0.01 * (k + 1),
                wob_n=1000.0 + k,
                bit_speed_rad_s=-1.0 if reverse else 1.0,
                stick=stick,
                bounce=bounce,
                reverse=reverse,
                stroke_m=0.1 * k,
                top_displacement_m=-0.01 * k,
                mid_seawater_u_m=2.0,
                mid_seawater_v_m=0.0,
                newton_iterations_max=k,
            )
        )
    summary = runner.summarize(rec, period_s=0.01)
    assert summary["reverse_rotation_events"] == 2
    assert summary["bit_bounce_events"] == 2
    assert summary["stick_fraction"] == pytest.approx(3 / 9)
    assert summary["stroke_m"] == {"min": 0.0, "max": pytest.approx(0.8)}
    assert summary["wob_n"]["mean"] == pytest.approx(1004.0)
    assert summary["newton_iterations_max"] == 8


def test_wob_peaks_of_known_sinusoids() -> None:
    t = np.arange(4000) * 0.01  # 40 s record: bins of 0.025 Hz
    wob = 80000.0 + 500.0 * np.sin(2 * np.pi * 0.5 * t) + 120.0 * np.cos(2 * np.pi * 2.0 * t)
    peaks = runner.wob_peaks(wob, 0.01)
    assert peaks[0] == {"freq_hz": pytest.approx(0.5), "amp_n": pytest.approx(500.0)}
    assert peaks[1] == {"freq_hz": pytest.approx(2.0), "amp_n": pytest.approx(120.0)}
    assert len(peaks) <= 5
    assert runner.wob_peaks([1.0], 0.01) == []

"""Tests of drillstring_sim.sweep: the sweep file, runs on a LocalCluster and on a real
``dask scheduler`` + ``dask worker`` cluster (127.0.0.1 only, free ports, stopped by PID),
resume after a kill, a diverging case, identity with serial runs, the report, and validate on
Dask.

The cases are tiny (100 m elements, 2 s records) so that the default suite stays fast.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

from drillstring_sim.config import default_config_path
from drillstring_sim.sweep import results as res
from drillstring_sim.sweep.case import STATUS_DIVERGED, STATUS_OK, run_case
from drillstring_sim.sweep.run import SweepRunError, run_sweep
from drillstring_sim.sweep.spec import SweepError, load_sweep

REPO_ROOT = Path(__file__).resolve().parents[1]
TIMING = ("summary.wall_s", "summary.build_s", "summary.real_time_factor")

# 4 cases: two converge, two (tolerance 1e-15 in 2 Newton iterations, one level of step
# subdivision: the model's re-solve of issue 9 rescues everything less) diverge in 0.3 s.
TINY = """
description: tiny test sweep
base: {base}
set:
  numerics.element_length_m: {element_m}
  numerics.record_length_s: {record_s}
  numerics.max_newton_iterations: 2
  numerics.max_step_subdivision_levels: 1
grid:
  platform.heave.amplitude_m: {heave}
  numerics.newton_tolerance: [1.0e-8, 1.0e-15]
"""


def _tiny(
    tmp_path: Path, record_s: float = 2.0, heave: str = "[0.5, 1.0]", element_m: float = 100.0
) -> Path:
    path = tmp_path / "tiny.yaml"
    text = TINY.format(
        base=default_config_path(), record_s=record_s, heave=heave, element_m=element_m
    )
    path.write_text(text)
    return path


def _comparable(row: dict[str, Any]) -> dict[str, Any]:
    """Everything of a row but timing and worker (and the table's empty cells)."""
    return {
        k: v
        for k, v in row.items()
        if k not in TIMING and k not in ("wall_s", "cpu_s", "worker") and v is not None
    }


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """The tiny sweep's rows computed serially in this process (no Dask)."""
    sweep = load_sweep(_tiny(tmp_path_factory.mktemp("serial")))
    rows = {}
    for case in sweep.cases:
        result = run_case(case.case_id, case.config, notify_start=lambda *_: None)
        rows[case.case_id] = res.make_row(case.index, case.case_id, case.values, result)
    return rows


# ---------------------------------------------------------------------------------------------
# The sweep file


def test_sweep_file_blocks_combine_and_random_samples_are_seeded(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(
        "base: default\n"
        "grid:\n  platform.heave.amplitude_m: [0.5, 1.0]\n"
        "zip:\n  platform.heave.period_s: [8.2, 11.2, 14.0]\n"
        "  sea.waves.period_s: [8.2, 11.2, 14.0]\n"
        "random:\n  samples: 4\n  seed: 7\n  ranges:\n"
        "    bit_rock.wob_static_n: [40000.0, 120000.0]\n"
        "    top_drive.rotary_speed_rad_s: {low: 2.0, high: 10.0, log: true}\n"
    )
    sweep = load_sweep(path, ["numerics.element_length_m=100"])
    assert len(sweep.cases) == 2 * 3 * 4
    assert sweep.axes == [
        "platform.heave.amplitude_m",
        "platform.heave.period_s",
        "sea.waves.period_s",
        "bit_rock.wob_static_n",
        "top_drive.rotary_speed_rad_s",
    ]
    assert sweep.kinds["sea.waves.period_s"] == "zip"
    for case in sweep.cases:
        v = case.values
        assert v["platform.heave.period_s"] == v["sea.waves.period_s"]  # zipped together
        assert 40000.0 <= v["bit_rock.wob_static_n"] <= 120000.0
        assert 2.0 <= v["top_drive.rotary_speed_rad_s"] <= 10.0
        assert case.config["numerics"]["element_length_m"] == 100.0
        assert case.config["bit_rock"]["wob_static_n"] == v["bit_rock.wob_static_n"]
    assert len({c.case_id for c in sweep.cases}) == len(sweep.cases)
    again = load_sweep(path, ["numerics.element_length_m=100"])
    assert [c.values for c in again.cases] == [c.values for c in sweep.cases]
    assert [c.case_id for c in again.cases] == [c.case_id for c in sweep.cases]
    other = load_sweep(path, ["numerics.element_length_m=50"])  # another config, other ids
    assert not {c.case_id for c in other.cases} & {c.case_id for c in sweep.cases}


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("grid:\n  platform.heave.amplitude_m: [1.0]\n", "base: missing"),
        ("base: nowhere.yaml\ngrid:\n  a.b: [1]\n", "base: 'nowhere.yaml': no such file"),
        ("base: default\n", "no axes"),
        ("base: default\nbogus: 1\ngrid:\n  a.b: [1]\n", "bogus: unknown key"),
        (
            "base: default\ngrid:\n  platform.heave.amplitude_m: [0.5, 25.0]\n",
            r"case 1 \(platform.heave.amplitude_m = 25.0\): platform.heave.amplitude_m: 25.0 "
            r"is out of range; allowed \[0, 20\] m",
        ),
        ("base: default\ngrid:\n  platform.heave.amplitud_m: [0.5]\n", "unknown key"),
        (
            "base: default\nzip:\n  platform.heave.period_s: [5.0, 8.0]\n"
            "  sea.waves.period_s: [5.0]\n",
            "one length; got platform.heave.period_s: 2, sea.waves.period_s: 1",
        ),
        (
            "base: default\ngrid:\n  platform.heave.amplitude_m: [0.5]\n"
            "zip:\n  platform.heave.amplitude_m: [1.0]\n",
            "already an axis of grid",
        ),
        ("base: default\ngrid:\n  platform.heave.amplitude_m: []\n", "non-empty list"),
        ("base: default\ngrid:\n  platform.heave.amplitude_m: [.nan]\n", "finite value"),
        (
            "base: default\nrandom:\n  samples: 3\n  ranges:\n    bit_rock.wob_static_n: [1, 2]\n",
            "random.seed: None is not allowed",
        ),
        (
            "base: default\nrandom:\n  samples: 3\n  seed: 1\n  ranges:\n"
            "    bit_rock.wob_static_n: [5, 2]\n",
            "low < high",
        ),
        ("base: default\ngrid:\n  platform.heave.amplitude_m: [0.5, 0.5]\n", "same config"),
        ("base: default\nset:\n  numerics.dt_s: -1\ngrid:\n  a.b: [1]\n", "numerics.dt_s: -1"),
    ],
)
def test_bad_sweep_files_give_one_line_errors(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(SweepError, match=match) as info:
        load_sweep(path)
    assert str(path) in str(info.value)


def test_shipped_example_sweeps_load() -> None:
    files = sorted((REPO_ROOT / "config" / "sweeps").glob("*.yaml"))
    names = {p.name: load_sweep(p) for p in files}
    assert {
        "compensator_gas_heave.yaml",
        "drift_current.yaml",
        "wob_rotary_stickslip.yaml",
        "bench12.yaml",
    } <= set(names)
    assert len(names["bench12.yaml"].cases) == 12
    assert names["wob_rotary_stickslip.yaml"].axes == [
        "bit_rock.wob_static_n",
        "top_drive.rotary_speed_rad_s",
    ]


def test_cli_rejects_a_bad_sweep_file_and_a_used_folder(tmp_path: Path) -> None:
    from drillstring_sim.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text("base: default\ngrid:\n  platform.heave.amplitude_m: [-1.0]\n")
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o")]) == 2
    used = tmp_path / "used"
    (used / res.CASES_DIR / "0123").mkdir(parents=True)
    (used / res.CASES_DIR / "0123" / res.RESULT_FILE).write_text("{}")
    with pytest.raises(SweepRunError, match="already holds a sweep: add --resume"):
        run_sweep(load_sweep(_tiny(tmp_path)), used, workers=1, progress=False)


# ---------------------------------------------------------------------------------------------
# Runs


def _check_outputs(out: Path, sweep: Any, serial: dict[str, dict[str, Any]]) -> list[dict]:
    import pyarrow.parquet as pq

    rows = pq.read_table(out / res.TABLE_PARQUET).to_pylist()
    assert [r["index"] for r in rows] == list(range(len(sweep.cases)))
    assert rows == res.read_table(out)
    csv_rows = (out / res.TABLE_CSV).read_text().splitlines()
    assert len(csv_rows) == 1 + len(rows) and csv_rows[0].startswith("index,case_id,platform.")
    for row in rows:
        assert row["worker"].startswith("tcp://127.0.0.1:")
        assert row["wall_s"] > 0 and 0 < row["cpu_s"] <= row["wall_s"] * 1.05 + 0.01
        assert _comparable(row) == _comparable(serial[row["case_id"]]), row["case_id"]
        d = res.case_dir(out, row["case_id"])
        saved = json.loads((d / res.RESULT_FILE).read_text())
        assert saved["status"] == row["status"]
        assert (d / res.SUMMARY_FILE).is_file()
        if row["status"] == STATUS_OK:
            assert row["error"] == ""
            assert (d / res.METRICS_FILE).is_file()
            assert row["summary.completed"] is True and row["summary.duration_s"] == 2.0
            assert math.isfinite(row["metrics.bit_speed.max"])
            assert row["summary.stick_fraction"] >= 0
            assert row["metrics.top_tension.max"] > row["metrics.top_tension.min"] > 0
        else:
            assert row["status"] == STATUS_DIVERGED
            # the model's physical account first (issue 25), then the solver's
            assert row["error"].startswith("SolverError: ")
            assert "time step to t = 0.2890 s did not" in row["error"]
            assert row["summary.completed"] is False
    statuses = sorted(r["status"] for r in rows)
    assert statuses == [STATUS_DIVERGED, STATUS_DIVERGED, STATUS_OK, STATUS_OK]
    return rows


@pytest.mark.timeout(240)
def test_sweep_on_local_cluster_matches_serial_runs(
    tmp_path: Path, serial_rows: dict[str, dict[str, Any]]
) -> None:
    from drillstring_sim.sweep.report import write_report

    sweep = load_sweep(_tiny(tmp_path))
    out = tmp_path / "out"
    outcome = run_sweep(sweep, out, workers=2, progress=False, dashboard_address=None)
    assert (outcome.ok, outcome.diverged, outcome.failed, outcome.skipped) == (2, 2, 0, 0)
    assert outcome.cluster is not None and outcome.cluster.local
    assert (outcome.cluster.workers, outcome.cluster.threads) == (2, 2)
    _check_outputs(out, sweep, serial_rows)
    manifest = res.read_manifest(out)
    assert manifest["axes"] == sweep.axes and len(manifest["cases"]) == 4

    md = write_report(out, ["summary.stick_fraction", "metrics.wob.min"])
    text = md.read_text()
    assert "2 diverged, 2 ok" in text and "## Cases that did not complete" in text
    # the table's columns carry their units (the axes' from the config schema)
    head = next(ln for ln in text.splitlines() if ln.startswith("| index |"))
    assert "| platform.heave.amplitude_m (m) |" in head, head
    assert "| numerics.newton_tolerance (" in head, head
    assert "| stick_fraction (-) | wob.min (N) |" in head, head
    pngs = sorted(p.name for p in (out / "report").glob("*.png"))
    assert "summary.stick_fraction__vs__platform.heave.amplitude_m.png" in pngs
    assert any("__map__platform.heave.amplitude_m__numerics.newton_tolerance" in p for p in pngs)
    assert all((out / "report" / p).stat().st_size > 5000 for p in pngs)
    assert f"(report/{pngs[0]})" in text


@pytest.mark.timeout(120)
def test_local_cluster_workers_are_single_threaded_warm_and_run_costliest_first() -> None:
    from drillstring_sim.sweep.cluster import Task, dask_client, run_tasks, warm_up

    def probe() -> tuple[Any, ...]:
        import sys

        import numba

        names = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
        threads = (*(os.environ.get(n) for n in names), str(numba.config.NUMBA_NUM_THREADS))
        model = sys.modules.get("drillstring_sim.model._jit")
        loaded = sum(1 for k in model.KERNELS if k.signatures) if model else 0
        return threads, "drillstring_sim.analysis.metrics" in sys.modules, loaded

    def stamp(name: str) -> tuple[str, float]:
        started = time.time()
        time.sleep(0.05)
        return name, started

    with dask_client(None, 1, dashboard_address=None) as (client, info):
        assert info.local and info.threads == 1
        warm = warm_up(client)
        assert warm.problems == [] and len(warm.workers) == 1, warm
        ((address, figures),) = warm.workers.items()
        assert figures["status"] == "ok" and 0 < figures["seconds"] <= warm.seconds
        threads, analysis_imported, kernels_loaded = client.run(probe)[address]
        assert threads == ("1", "1", "1", "1")
        assert analysis_imported and kernels_loaded > 0  # the cases' imports and kernels are in

        costs = {"a": 1.0, "b": 5.0, "c": 3.0, "d": 3.0, "e": 0.5}
        started: dict[str, float] = {}
        tasks = [Task(n, stamp, (n,), cost=c) for n, c in costs.items()]
        run_tasks(client, tasks, lambda _n, value: started.__setitem__(*value))
        assert sorted(started, key=started.__getitem__) == ["b", "c", "d", "a", "e"]
        # one case per worker thread at a time: the next one waits on the scheduler
        saturation = client.run_on_scheduler(
            lambda dask_scheduler: dask_scheduler.WORKER_SATURATION
        )
        assert saturation == 1.0


def test_estimated_cost_grows_with_elements_and_steps() -> None:
    from drillstring_sim.config import read_config_file
    from drillstring_sim.sweep.case import estimated_cost

    base = read_config_file(default_config_path())
    cost = estimated_cost(base)
    finer = json.loads(json.dumps(base))
    finer["numerics"]["element_length_m"] = base["numerics"]["element_length_m"] / 2
    longer = json.loads(json.dumps(base))
    longer["numerics"]["record_length_s"] = 2 * base["numerics"]["record_length_s"]
    assert estimated_cost(finer) == pytest.approx(2 * cost, rel=0.02)
    assert estimated_cost(longer) == pytest.approx(2 * cost)
    assert estimated_cost({"numerics": {}}) == 1.0  # no estimate: every case alike


def test_case_tasks_form_one_dask_task_group() -> None:
    """One group (whatever the case names), so that Dask queues the cases on the scheduler."""
    from distributed.utils import key_split_group

    from drillstring_sim.sweep.cluster import TASK_KEY_PREFIX, task_key, task_name

    for token in ("0123abcd", "deadbeef", "12345678"):
        for name in ("c19082e5abcdef12", "1a2b3c4d5e6f7a8b", "tiny", "s3_3_sl15", "a-b"):
            key = task_key(token, name)
            assert key_split_group(key) == TASK_KEY_PREFIX and task_name(key) == name


def test_bench_timeline_says_where_the_wall_time_went() -> None:
    from drillstring_sim.sweep.bench import timeline
    from drillstring_sim.sweep.cluster import ClusterInfo
    from drillstring_sim.sweep.run import SweepOutcome

    def task(case_id: str, worker: str, start: float, stop: float) -> dict[str, Any]:
        return {
            "key": f"drillstring_sim_case-0123abcd-{case_id}",
            "worker": worker,
            "phases": [
                {"action": "deserialize", "start_s": start - 0.1, "stop_s": start},
                {"action": "compute", "start_s": start, "stop_s": stop},
            ],
        }

    outcome = SweepOutcome(out_dir=Path("."), cases=3, wall_s=10.0)
    outcome.cluster = ClusterInfo("tcp://x", True, 2, 2, None)
    outcome.task_stream = [
        task("c1", "w1", 0.5, 4.5),
        task("c2", "w1", 5.0, 9.0),
        task("c3", "w2", 0.2, 6.2),
    ]
    outcome.arrived_s = {"c1": 4.6, "c2": 9.3, "c3": 6.2}
    tl = timeline(outcome)
    assert tl["workers"]["w1"] == {
        "tasks": 2,
        "compute_s": 8.0,
        "idle_before_first_s": 0.5,
        "idle_between_s": 0.5,
        "idle_after_last_s": 1.0,
    }
    assert tl["workers"]["w2"]["idle_after_last_s"] == pytest.approx(3.8)
    assert tl["outside_cases_s"] == pytest.approx(20.0 - 14.0)
    assert tl["result_lag_s"] == {"mean": pytest.approx(0.1333, abs=1e-4), "max": 0.3}


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Procs:
    """Processes started by a test, each in its own session, stopped by PID."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.procs: list[subprocess.Popen] = []

    def start(self, name: str, args: list[str], env: dict[str, str]) -> subprocess.Popen:
        log = (self.log_dir / f"{name}.log").open("wb")
        proc = subprocess.Popen(
            args, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
        )
        log.close()
        self.procs.append(proc)
        return proc

    def logs(self) -> str:
        return "\n".join(p.read_text(errors="replace")[-2000:] for p in self.log_dir.glob("*.log"))

    def stop_all(self, timeout_s: float = 15.0) -> None:
        for proc in reversed(self.procs):  # workers first, then the scheduler
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for proc in self.procs:
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(5)


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[_Procs]:
    started = _Procs(tmp_path)
    yield started
    started.stop_all()


def _dask_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH")) if p)
    for name in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env.pop(name, None)  # the sweep's worker plugin must set them
    return env


@pytest.mark.timeout(240)
def test_sweep_on_a_dask_scheduler_and_two_workers(
    tmp_path: Path, procs: _Procs, serial_rows: dict[str, dict[str, Any]]
) -> None:
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("no `dask` command beside the interpreter")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = _dask_env()
    procs.start(
        "scheduler",
        [str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        env,
    )
    for k in range(2):
        procs.start(
            f"worker{k}",
            [
                str(dask),
                "worker",
                address,
                "--host",
                "127.0.0.1",
                "--nthreads",
                "1",
                "--nworkers",
                "1",
                "--no-dashboard",
                "--death-timeout",
                "60",
            ],
            env,
        )
    from distributed import Client

    deadline = time.monotonic() + 90.0
    client = None
    while client is None and time.monotonic() < deadline:
        try:
            client = Client(address, timeout=5)
        except OSError:
            time.sleep(0.5)
    assert client is not None, procs.logs()
    try:
        client.wait_for_workers(2, timeout=max(1.0, deadline - time.monotonic()))
    finally:
        client.close()

    sweep = load_sweep(_tiny(tmp_path))
    out = tmp_path / "out"
    outcome = run_sweep(sweep, out, scheduler=address, progress=False)
    assert outcome.cluster is not None and not outcome.cluster.local
    assert outcome.cluster.workers == 2 and outcome.cluster.scheduler == address
    assert (outcome.ok, outcome.diverged, outcome.failed) == (2, 2, 0)
    _check_outputs(out, sweep, serial_rows)

    with Client(address, timeout=10) as c:  # the sweep's plugin set the thread variables
        values = c.run(lambda: os.environ.get("NUMBA_NUM_THREADS"))
        assert list(values.values()) == ["1", "1"]


@pytest.mark.timeout(300)
def test_resume_after_a_killed_sweep(tmp_path: Path) -> None:
    # 4 converging cases of about 1 s each (after the worker's start), so that the kill
    # lands after the first result and well before the last
    sweep_path = _tiny(tmp_path, record_s=5.0, heave="[0.25, 0.5, 0.75, 1.0]", element_m=50.0)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "drillstring_sim.sweep.cli",
            str(sweep_path),
            "--out",
            str(out),
            "--workers",
            "1",
            "--no-progress",
        ],
        env=_dask_env(),
        stdout=subprocess.DEVNULL,
        stderr=(tmp_path / "sweep.log").open("wb"),
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120.0
        done: list[Path] = []
        while time.monotonic() < deadline and proc.poll() is None:
            done = sorted((out / res.CASES_DIR).glob(f"*/{res.RESULT_FILE}"))
            if done:
                break
            time.sleep(0.2)
        assert proc.poll() is None, (tmp_path / "sweep.log").read_text()
        assert done, (tmp_path / "sweep.log").read_text()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)  # the client, its scheduler and its worker
        proc.wait(10)
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:  # the killed group is gone
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.2)
    else:
        pytest.fail("processes of the killed sweep are still running")

    finished = {p.parent.name: p.read_text() for p in (out / res.CASES_DIR).glob("*/result.json")}
    sweep = load_sweep(sweep_path)
    assert 1 <= len(finished) < len(sweep.cases)
    with pytest.raises(SweepRunError, match="--resume"):
        run_sweep(sweep, out, workers=1, progress=False)
    outcome = run_sweep(sweep, out, workers=2, resume=True, progress=False, dashboard_address=None)
    assert outcome.skipped == len(finished)
    assert outcome.ran == len(sweep.cases) - len(finished)
    for case_id, text in finished.items():  # kept, not run again
        assert (res.case_dir(out, case_id) / res.RESULT_FILE).read_text() == text
    rows = res.read_table(out)
    assert [r["index"] for r in rows] == list(range(8))
    for r in rows:  # the 1e-15 cases diverge within 0.5 s; the others may later (2 iterations)
        if r["numerics.newton_tolerance"] < 1e-12:
            assert r["status"] == STATUS_DIVERGED and r["summary.n_outputs"] < 50, r
        else:
            assert r["status"] in (STATUS_OK, STATUS_DIVERGED) and r["summary.n_outputs"] > 0, r
    assert any(r["status"] == STATUS_OK for r in rows)
    again = run_sweep(sweep, out, resume=True, progress=False)  # nothing left: no cluster
    assert (again.ran, again.skipped, again.cluster) == (0, 8, None)


# ---------------------------------------------------------------------------------------------
# validate on Dask


@pytest.mark.timeout(240)
def test_validate_on_dask_matches_serial_runs() -> None:
    import numpy as np

    from drillstring_sim.config import cases_dir
    from drillstring_sim.validation import cases as v

    overrides = ("numerics.element_length_m=100",)
    tasks = [
        v.CaseTask(name, str(cases_dir() / f"{name}.yaml"), overrides, 3.0)
        for name in ("s3_3_sl10", "s3_5_heave1_5")
    ]
    missing = v.CaseTask("missing", str(cases_dir() / "no_such_case.yaml"), overrides, 3.0)
    lines: list[str] = []
    runs = v.run_tasks([*tasks, missing], jobs=2, log=lines.append)
    assert sorted(runs) == ["missing", "s3_3_sl10", "s3_5_heave1_5"]
    assert (runs["missing"].error or "").startswith("ConfigError: ")
    assert "cannot read configuration file" in (runs["missing"].error or "")
    assert any(ln.startswith("validate: LocalCluster tcp://127.0.0.1:") for ln in lines)
    for t in tasks:
        serial = v.run_case(t.path, list(t.overrides), t.duration_s, name=t.name)
        run = runs[t.name]
        assert run.error is None and serial.error is None
        assert run.metrics == serial.metrics
        assert run.info == serial.info
        assert run.record is not None and serial.record is not None
        for name in ("t_s", "wob_n", "bit_speed_rad_s", "top_tension_n", "profile_u_m"):
            assert np.array_equal(getattr(run.record, name), getattr(serial.record, name))


@pytest.mark.timeout(240)
def test_cli_sweep_with_bags_and_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], serial_rows: dict[str, dict[str, Any]]
) -> None:
    """`sweep --bags --json --report`: the runner's bag per case; its summary figures equal the
    bag-less path's."""
    from drillstring_sim.cli import main

    sweep_path = _tiny(tmp_path, heave="[0.5]")
    out = tmp_path / "out"
    args = ["--workers", "2", "--bags", "--json", "--no-progress", "--report"]
    code = main(["sweep", str(sweep_path), "--out", str(out), *args])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert (summary["cases"], summary["ok"], summary["diverged"], summary["workers"]) == (
        2,
        1,
        1,
        2,
    )
    rows = res.read_table(out)
    for row in rows:
        assert (res.case_dir(out, row["case_id"]) / "bag" / "metadata.yaml").is_file()
    ok = next(r for r in rows if r["status"] == STATUS_OK)
    serial = serial_rows[ok["case_id"]]
    assert ok["summary.messages"] > 0  # the runner's count of bag messages
    for key in ("summary.wob_n.mean", "summary.stick_fraction", "summary.stroke_m.max"):
        assert ok[key] == serial[key], key
    assert (out / "report.md").is_file()


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_a_case_whose_worker_dies_is_a_failed_row(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A worker process that dies in a case (here: os._exit) gives a `failed` row; the other
    cases complete and the sweep goes on."""
    import dask

    from drillstring_sim.sweep import run as sweep_run

    def dying(case_id: str, config: dict[str, Any], bag_dir: str | None) -> dict[str, Any]:
        if config["platform"]["heave"]["amplitude_m"] == 1.0:
            os._exit(3)  # a crash, not an exception
        return run_case(case_id, config, bag_dir)

    monkeypatch.setattr(sweep_run, "run_case", dying)
    sweep = load_sweep(_tiny(tmp_path))
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        outcome = run_sweep(
            sweep, tmp_path / "out", workers=2, progress=False, dashboard_address=None
        )
    assert (outcome.ok, outcome.diverged, outcome.failed) == (1, 1, 2)
    rows = res.read_table(tmp_path / "out")
    for row in rows:
        if row["platform.heave.amplitude_m"] == 1.0:
            assert row["status"] == "failed" and row["error"].startswith("KilledWorker"), row
    # a failed case runs again with --resume --retry-failed (here it dies again)
    again = run_sweep(
        sweep, tmp_path / "out", workers=1, resume=True, retry_failed=True, progress=False
    )
    assert (again.skipped, again.ran) == (2, 2)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_example_sweeps_smoke_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The shipped examples on a coarse mesh and a 20 s record, through the CLI with --report;
    the compensator stroke grows with the heave amplitude at every gas volume."""
    from drillstring_sim.cli import main

    smoke = ["--set", "numerics.element_length_m=100", "--set", "numerics.record_length_s=20"]
    for name in ("compensator_gas_heave", "drift_current", "wob_rotary_stickslip"):
        out = tmp_path / name
        path = REPO_ROOT / "config" / "sweeps" / f"{name}.yaml"
        args = ["--out", str(out), "--workers", "2", "--no-progress", "--json", "--report"]
        assert main(["sweep", str(path), *args, *smoke]) == 0
        summary = json.loads(capsys.readouterr().out)
        assert summary["ran"] == summary["cases"] == len(load_sweep(path).cases)
        assert (out / "report.md").is_file() and any((out / "report").glob("*__map__*.png"))
        rows = res.read_table(out)
        assert all(r["status"] == STATUS_OK for r in rows), [r["error"] for r in rows]
        if name == "compensator_gas_heave":
            for v0 in (5.25, 10.5, 21.0):
                stroke = [
                    r["metrics.stroke.range"]
                    for r in sorted(rows, key=lambda r: r["platform.heave.amplitude_m"])
                    if r["compensator.gas_volume_m3"] == v0
                ]
                assert stroke == sorted(stroke) and stroke[0] < stroke[-1], (v0, stroke)


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_bench_workers_reports_speedup_and_identical_results(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from drillstring_sim.cli import main

    path = _tiny(tmp_path, heave="[0.25, 0.5, 0.75]")
    args = ["--out", str(tmp_path / "b"), "--bench-workers", "1,2", "--json", "--no-progress"]
    assert main(["sweep", str(path), *args]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["cases"] == 6 and [r["workers"] for r in report["runs"]] == [1, 2]
    for run in report["runs"]:
        assert run["identical_to_first"] is True and run["ran"] == 6
        assert run["wall_s"] > 0 and 0 < run["cpu_share"] <= 1.05
        assert run["load_average_1min_before"] >= 0
        # the sweep is timed on a warm cluster; start and warm-up are reported apart
        assert len(run["warmup"]["per_worker_s"]) == run["workers"]
        assert run["warmup"]["problems"] == []
        assert run["end_to_end_s"] > run["startup_s"] + run["warmup_s"] + run["wall_s"]
        workers = run["timeline"]["workers"]
        assert len(workers) == run["workers"] and sum(w["tasks"] for w in workers.values()) == 6
        assert run["timeline"]["outside_cases_s"] >= 0
    first, second = report["runs"]
    assert first["speedup_vs_first"] == 1.0 == first["speedup_end_to_end_vs_first"]
    assert second["speedup_vs_first"] == pytest.approx(first["wall_s"] / second["wall_s"], rel=0.01)
    assert second["speedup_end_to_end_vs_first"] == pytest.approx(
        first["end_to_end_s"] / second["end_to_end_s"], rel=0.01
    )
    assert (tmp_path / "b" / "bench-r1-w2" / "results.parquet").is_file()


def test_report_columns_name_their_units() -> None:
    from drillstring_sim.sweep.report import column_unit, with_unit

    assert column_unit("platform.heave.amplitude_m") == "m"
    assert column_unit("string.segments.0.length_m") == "m"
    assert column_unit("compensator.gas_volume_m3") == "m^3"
    assert column_unit("metrics.spectra.wob.components.heave.true_amp") == "N"
    assert column_unit("metrics.stroke.range") == "m"
    assert column_unit("metrics.mid_seawater_u_speed.max") == "m/s"
    assert column_unit("metrics.top_tension.range") == "N"
    assert column_unit("metrics.spectra.bit_speed.peaks.0.true_freq_hz") == "Hz"
    assert column_unit("metrics.stick_slip.stick_time_s") == "s"
    assert column_unit("metrics.events.bounce_entries") == "-"
    assert column_unit("summary.wob_n.mean") == "N"
    assert column_unit("summary.stick_fraction") == "-"
    assert column_unit("no.such.key") is None
    assert with_unit("wob.min", "metrics.wob.min") == "wob.min (N)"
    assert with_unit("x", "no.such.key") == "x"

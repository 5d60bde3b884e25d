"""Controller sweeps: a sweep that names a HIL scenario and varies controller parameters and
configuration keys together, its cases run in process on Dask (docs/sweeps.md).

Tiny cases (100 m elements, 2 s) on a LocalCluster in the default suite; on a real ``dask
scheduler`` + ``dask worker`` pair on 127.0.0.1 in the slow suite.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

from drillstring_sim.sweep import results as res
from drillstring_sim.sweep.control_case import run_control_case
from drillstring_sim.sweep.run import SweepRunError, run_sweep
from drillstring_sim.sweep.spec import SweepError, load_sweep

REPO = Path(__file__).resolve().parents[1]
SCENARIO = """
name: tiny_control
overrides: [numerics.element_length_m=100]
duration_s: 2.0
analysis_start_s: 0.5
controllers:
  - node: softtorque_node
    parameters: {accel_max_rad_s2: 2.0}
  - node: ahc_node
"""
SWEEP = """
description: tiny controller sweep
scenario: scenario.yaml
baseline: true
grid:
  controllers.softtorque_node.impedance_factor: [1.0, 2.0]
  platform.heave.amplitude_m: [0.5, 1.0]
"""


def _files(tmp_path: Path, sweep: str = SWEEP, scenario: str = SCENARIO) -> Path:
    (tmp_path / "scenario.yaml").write_text(scenario)
    path = tmp_path / "sweep.yaml"
    path.write_text(sweep)
    return path


def test_a_controller_sweep_has_controlled_cases_and_one_baseline_per_configuration(
    tmp_path: Path,
) -> None:
    sweep = load_sweep(_files(tmp_path))
    assert sweep.scenario is not None and sweep.baseline
    assert len(sweep.cases) == 6
    controlled, baselines = sweep.cases[:4], sweep.cases[4:]
    for case in controlled:
        (st, st_params), (ahc, ahc_params) = case.controllers
        assert (st, ahc) == ("softtorque_node", "ahc_node") and ahc_params == {}
        assert st_params == {
            "accel_max_rad_s2": 2.0,
            "impedance_factor": case.values["controllers.softtorque_node.impedance_factor"],
        }
        # the scenario's overrides, the node's output period, then the config axis
        assert case.overrides[:2] == (
            "numerics.element_length_m=100",
            "numerics.output_period_s=0.01",
        )
        assert (
            case.config["platform"]["heave"]["amplitude_m"]
            == case.values["platform.heave.amplitude_m"]
        )
        assert "controllers" not in case.config
    assert [b.controllers for b in baselines] == [(), ()]
    assert [b.values["controllers.softtorque_node.impedance_factor"] for b in baselines] == [
        None,
        None,
    ]
    # a case and its baseline share the configuration, not the identity
    assert {b.config_id for b in baselines} == {c.config_id for c in controlled}
    assert len({c.case_id for c in sweep.cases}) == 6
    manifest = sweep.manifest()
    assert manifest["scenario"]["duration_s"] == 2.0
    assert [c.get("controlled") for c in manifest["cases"]] == [True] * 4 + [False] * 2


@pytest.mark.parametrize(
    ("sweep", "scenario", "match"),
    [
        (
            "base: default\ngrid:\n  controllers.softtorque_node.impedance_factor: [1.0]\n",
            SCENARIO,
            "a controller parameter needs a scenario",
        ),
        (
            "scenario: scenario.yaml\ngrid:\n  controllers.pid_node.kp: [1.0]\n",
            SCENARIO,
            "a node of the scenario (softtorque_node, ahc_node)",
        ),
        (
            "scenario: scenario.yaml\ngrid:\n  controllers.ahc_node.gain: [1.0]\n",
            SCENARIO,
            "ahc_node has no parameter 'gain'",
        ),
        (
            "scenario: scenario.yaml\ngrid:\n  controllers.softtorque_node.impedance_factor: "
            "[1.0, 50.0]\n",
            SCENARIO,
            "case 1 (controllers.softtorque_node.impedance_factor = 50.0): softtorque_node: "
            "parameter impedance_factor = 50.0 outside [0.1, 20]",
        ),
        (
            "base: default\nscenario: scenario.yaml\ngrid:\n  platform.heave.amplitude_m: [1]\n",
            SCENARIO,
            "give base or scenario, not both",
        ),
        (
            "base: default\nbaseline: true\ngrid:\n  platform.heave.amplitude_m: [1.0]\n",
            SCENARIO,
            "baseline: needs a scenario",
        ),
        (
            "scenario: scenario.yaml\ngrid:\n  platform.heave.amplitude_m: [1.0]\n",
            "duration_s: 1\ncontrollers: [{node: example_controller}]\n",
            "runs only as a ROS node",
        ),
        (
            "scenario: missing.yaml\ngrid:\n  platform.heave.amplitude_m: [1.0]\n",
            SCENARIO,
            "cannot read the scenario",
        ),
    ],
)
def test_bad_controller_sweeps_give_one_line_errors(
    tmp_path: Path, sweep: str, scenario: str, match: str
) -> None:
    with pytest.raises(SweepError) as info:
        load_sweep(_files(tmp_path, sweep, scenario))
    assert match in str(info.value) and "\n" not in str(info.value)


def _serial(sweep: Any) -> dict[str, dict[str, Any]]:
    scn = sweep.scenario
    return {
        c.case_id: run_control_case(
            c.case_id,
            c.config,
            c.controllers,
            scn.duration_s,
            scn.analysis_start_s,
            notify_start=lambda *_: None,
        )
        for c in sweep.cases
    }


def _check(out: Path, sweep: Any, serial: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    rows = res.read_table(out)
    assert len(rows) == len(sweep.cases)
    by_id = {r["case_id"]: r for r in rows}
    for case in sweep.cases:
        row = by_id[case.case_id]
        assert row["status"] == "ok", row["error"]
        assert row["controlled"] is bool(case.controllers)
        result = json.loads((res.case_dir(out, case.case_id) / res.RESULT_FILE).read_text())
        assert result["kpis"] == json.loads(json.dumps(serial[case.case_id]["kpis"]))
        assert row["kpis.stick_fraction"] == result["kpis"]["stick_fraction"]
        assert math.isfinite(row["kpis.wob_heave_amplitude_n"])
        assert row["summary.command_rejections"] == 0
    for case in sweep.cases[:4]:  # the baseline's KPIs beside each controlled case's
        base = next(c for c in sweep.cases[4:] if c.config_id == case.config_id)
        row = by_id[case.case_id]
        assert row["baseline.kpis.wob_std_n"] == by_id[base.case_id]["kpis.wob_std_n"]
        assert row["kpis.wob_std_n"] != row["baseline.kpis.wob_std_n"]  # the controllers act
    return rows


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, dict[str, dict[str, Any]]]:
    sweep = load_sweep(_files(tmp_path_factory.mktemp("tiny")))
    return sweep, _serial(sweep)


def test_controller_sweep_on_a_local_cluster(tmp_path: Path, tiny) -> None:
    from drillstring_sim.sweep.report import write_report

    sweep, serial = tiny
    out = tmp_path / "out"
    outcome = run_sweep(sweep, out, workers=2, progress=False, dashboard_address=None)
    assert (outcome.ok, outcome.diverged, outcome.failed) == (6, 0, 0)
    assert outcome.cluster is not None and outcome.cluster.local
    _check(out, sweep, serial)
    md = write_report(out)
    text = md.read_text()
    assert "## Baselines (no controller)" in text and "scenario: `" in text
    pngs = sorted(p.name for p in (out / "report").glob("*.png"))
    heat = (
        "kpis.stick_fraction__map__controllers.softtorque_node.impedance_factor"
        "__platform.heave.amplitude_m.png"
    )
    assert heat in pngs
    # --bags makes no sense in process
    with pytest.raises(SweepRunError, match="records no bags"):
        run_sweep(sweep, tmp_path / "bags", bags=True, progress=False)


def test_a_case_equals_hil_in_process_on_its_configuration(tmp_path: Path, tiny) -> None:
    """A controller case is `hil --in-process` of its configuration and parameters."""
    from drillstring_sim.hil.inprocess import run_in_process
    from drillstring_sim.hil.scenario import load_scenario

    sweep, serial = tiny
    case = sweep.cases[3]  # impedance factor 2.0, heave 1.0 m
    scn_path = tmp_path / "case.yaml"
    scn_path.write_text(
        "name: case3\noverrides: [numerics.element_length_m=100, platform.heave.amplitude_m=1.0]"
        "\nduration_s: 2.0\nanalysis_start_s: 0.5\ncontrollers:\n"
        "  - node: softtorque_node\n    parameters: {accel_max_rad_s2: 2.0, impedance_factor: 2.0}"
        "\n  - node: ahc_node\n"
    )
    result = run_in_process(load_scenario(scn_path), tmp_path / "hil", report=False, log=print)
    from drillstring_sim.analysis.metrics import to_json

    kpis = serial[case.case_id]["kpis"]
    for key, value in kpis.items():
        assert to_json(result["controlled"][key]) == value, key
    base = next(c for c in sweep.cases[4:] if c.config_id == case.config_id)
    assert result["baseline"]["wob_std_n"] == serial[base.case_id]["kpis"]["wob_std_n"]


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_controller_sweep_on_a_dask_scheduler_and_a_worker(tmp_path: Path, tiny) -> None:
    from test_sweep import _dask_env, _free_port, _Procs

    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("no `dask` command beside the interpreter")
    sweep, serial = tiny
    procs = _Procs(tmp_path)
    try:
        port = _free_port()
        address = f"tcp://127.0.0.1:{port}"
        env = _dask_env()
        procs.start(
            "scheduler",
            [str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            env,
        )
        procs.start(
            "worker",
            [
                str(dask),
                "worker",
                address,
                "--host",
                "127.0.0.1",
                "--nthreads",
                "1",
                "--nworkers",
                "2",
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
        out = tmp_path / "out"
        outcome = run_sweep(sweep, out, scheduler=address, progress=False)
        assert outcome.cluster is not None and not outcome.cluster.local
        assert outcome.cluster.workers == 2
        assert (outcome.ok, outcome.failed) == (6, 0)
        _check(out, sweep, serial)
    finally:
        procs.stop_all()


def test_shipped_controller_sweeps_load() -> None:
    for name, cases in (("softtorque_impedance_heave", 15), ("ahc_gain_heave_period", 12)):
        sweep = load_sweep(REPO / "config" / "sweeps" / f"{name}.yaml")
        assert len(sweep.cases) == cases and sweep.scenario is not None and sweep.baseline
        assert any(a.startswith("controllers.") for a in sweep.axes)


def test_bench_docs_block_of_a_controller_sweep(tmp_path: Path, tiny) -> None:
    from drillstring_sim.cli import main
    from drillstring_sim.sweep.bench import run_bench

    sweep, _ = tiny
    bench = run_bench(sweep, tmp_path / "bench", [1], progress=False, log=lambda _l: None)
    assert bench["runs"][0]["identical_to_first"] and bench["date_utc"]
    (tmp_path / "bench.json").write_text(json.dumps(bench))
    docs = tmp_path / "docs" / "sweeps.md"
    docs.parent.mkdir()
    docs.write_text("# x\n\n<!-- sweep-sweep:begin -->\nold\n<!-- sweep-sweep:end -->\ntail\n")
    args = ["sweep-report", str(tmp_path / "bench"), "--bench-json", str(tmp_path / "bench.json")]
    assert main([*args, "--write-docs", str(docs)]) == 0
    text = docs.read_text()
    assert "old" not in text and text.endswith("<!-- sweep-sweep:end -->\ntail\n")
    assert "| 1 | 1 |" in text and "Baselines (the scenario without its controller)" in text
    maps = list((tmp_path / "docs" / "sweeps" / "sweep").glob("*__map__*.png"))
    assert maps and all(f"(sweeps/sweep/{p.name})" in text for p in maps)

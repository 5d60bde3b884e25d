"""pytest fixture: ``sim_node`` in lockstep on a private DDS domain, for controller tests.

Enable it in a test suite's ``conftest.py`` with ``pytest_plugins = ["drillstring_sim.testing"]``
and drive the loop in a few lines (docs/controllers.md)::

    def test_my_controller(lockstep_sim):
        sim = lockstep_sim(wait_for=["rotary_speed_cmd"], duration_s=2.0,
                           overrides=["numerics.element_length_m=100"])
        sim.start_node(["python3", "my_controller.py"], {"gain": 0.5})  # or "softtorque_node"
        assert sim.run(timeout_s=120) == 0     # sim_node steps 2 s, one period per command
        rec = sim.record()                     # analysis.loader.Record of the bag
        assert sim.lockstep_timeouts == 0      # the controller answered every sample

Each ``lockstep_sim(...)`` gets its own random ``ROS_DOMAIN_ID`` with
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (``sim.env``, ``sim.domain_id``: use them for
in-process rclpy nodes, ``rclpy.init(domain_id=sim.domain_id)``). Controllers are started
before ``sim_node`` so that no sample is stepped before they are up; every process is stopped
at the end of the test, and every wait is bounded.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

from drillstring_sim.hil.processes import NodeProcess, counted_total, private_ros_env

__all__ = ["LockstepSim", "lockstep_sim"]

LOCKSTEP_TIMEOUT_MARK = "lockstep: no new message"


class LockstepSim:
    """A ``sim_node`` in ``clock_mode`` lockstep and the nodes under test, on one domain."""

    def __init__(
        self,
        work_dir: Path,
        *,
        config_file: str | None = None,
        overrides: Sequence[str] = (),
        wait_for: Sequence[str] = (),
        duration_s: float = 0.0,
        params: Mapping[str, Any] | None = None,
    ) -> None:
        self.work_dir = Path(work_dir)
        self.domain_id = random.SystemRandom().randint(1, 101)
        self.env = private_ros_env(self.domain_id)
        self.bag_dir = self.work_dir / "bags"
        self.sim_params: dict[str, Any] = {
            "clock_mode": "lockstep",
            "duration_s": float(duration_s),
            "bag_dir": str(self.bag_dir),
            "lockstep_timeout_s": 30.0,
            **(params or {}),
        }
        if config_file:
            self.sim_params["config_file"] = str(config_file)
        if overrides:
            self.sim_params["overrides"] = list(overrides)
        if wait_for:
            self.sim_params["lockstep_wait_for"] = list(wait_for)
        self.sim: NodeProcess | None = None
        self.nodes: list[NodeProcess] = []

    def start_node(
        self, node: str | Sequence[str], params: Mapping[str, Any] | None = None
    ) -> NodeProcess:
        """Start a node under test (a packaged node's name or a command line)."""
        log = self.work_dir / f"node{len(self.nodes)}.log"
        proc = NodeProcess(node, params or {}, self.env, log, cwd=self.work_dir)
        self.nodes.append(proc)
        return proc

    def start(self) -> NodeProcess:
        """Start ``sim_node`` (after the nodes under test)."""
        if self.sim is None:
            self.sim = NodeProcess(
                "sim_node",
                self.sim_params,
                self.env,
                self.work_dir / "sim_node.log",
                cwd=self.work_dir,
            )
        return self.sim

    def run(self, timeout_s: float = 300.0) -> int:
        """Start ``sim_node`` and wait for it to end (``duration_s`` > 0); its exit code.

        Fails the test at the timeout or when a node under test dies first."""
        if not self.sim_params["duration_s"] > 0.0:
            raise ValueError("run() needs duration_s > 0 (else use start() and ~/step)")
        sim = self.start()
        waited = 0.0
        while True:
            rc = sim.wait(0.5)
            if rc is not None:
                return rc
            waited += 0.5
            for node in self.nodes:
                if not node.running():
                    pytest.fail(f"{node.name} exited during the run:\n{node.output()[-2000:]}")
            if waited > timeout_s:
                pytest.fail(f"sim_node did not end within {timeout_s} s:\n{sim.output()[-2000:]}")

    @property
    def lockstep_timeouts(self) -> int:
        """How many synchronous waits ended at lockstep_timeout_s (0: every sample answered)."""
        return 0 if self.sim is None else counted_total(self.sim.output(), "lockstep")

    def bag(self) -> Path:
        """The bag folder of the run."""
        folders = sorted(p for p in self.bag_dir.iterdir() if (p / "metadata.yaml").is_file())
        assert len(folders) == 1, f"expected one bag in {self.bag_dir}, found {folders}"
        return folders[0]

    def record(self) -> Any:
        """The run as an :class:`~drillstring_sim.analysis.loader.Record`."""
        from drillstring_sim.analysis.loader import load_record

        return load_record(self.bag())

    def stop(self) -> None:
        """Stop every process (nodes under test first)."""
        for node in self.nodes:
            node.stop()
        if self.sim is not None:
            self.sim.stop()


@pytest.fixture
def lockstep_sim(tmp_path: Path) -> Iterator[Callable[..., LockstepSim]]:
    """Factory of :class:`LockstepSim` benches (keyword arguments as its constructor)."""
    benches: list[LockstepSim] = []

    def _make(**kwargs: Any) -> LockstepSim:
        bench = LockstepSim(tmp_path / f"bench{len(benches)}", **kwargs)
        bench.work_dir.mkdir(parents=True, exist_ok=True)
        benches.append(bench)
        return bench

    yield _make
    for bench in benches:
        bench.stop()

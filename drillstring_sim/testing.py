"""pytest fixture: ``sim_node`` in lockstep on a private DDS domain, for controller tests.

Enable it in a test suite's ``conftest.py`` with ``pytest_plugins = ["drillstring_sim.testing"]``
and drive the loop in a few lines (docs/controllers.md; docs/examples/my_controller/ is a
complete example that the project's tests run as written)::

    def test_my_controller(lockstep_sim):
        sim = lockstep_sim(wait_for=["rotary_speed_cmd"], duration_s=2.0,
                           config_file="my_case.yaml",      # relative: to the test's folder
                           overrides=["numerics.element_length_m=100"])
        sim.start_node(["python3", "my_controller.py"], {"gain": 0.5})  # or "softtorque_node"
        sim.run(timeout_s=120)          # sim_node steps 2 s, one period per command; returns 0
        rec = sim.record()              # analysis.loader.Record of the bag
        assert rec.top_drive_speed_rad_s[-100:].min() > 0.1

What the fixture resolves from the caller (the test that asks for it):

- a command's interpreter ``python``/``python3`` is the test's own (``sys.executable``, the
  venv that has rclpy and drillstring_sim), and a relative path in a command or in
  ``config_file`` is taken from the test file's folder when it exists there;
- every bench leases its own ``ROS_DOMAIN_ID`` (never the test session's, never another
  bench's while it runs; hil.processes.lease_domain) with
  ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (``sim.env``, ``sim.domain_id``: use them for
  in-process rclpy nodes, ``rclpy.init(domain_id=sim.domain_id)``);
- :meth:`LockstepSim.run` fails the test, with the process's own error line, when ``sim_node``
  exits with an error, when a node under test exits during the run, at the first lockstep
  timeout (a period stepped without the controller's answer: the loop is no longer the
  deterministic closed loop it claims to be) and at ``timeout_s``.

Controllers are started before ``sim_node`` so that no sample is stepped before they are up;
every process is stopped and the domain given back at the end of the test, and every wait is
bounded.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import pytest

from drillstring_sim.hil.processes import NodeProcess, error_line, lease_domain, private_ros_env

__all__ = ["LockstepSim", "lockstep_sim"]

LOCKSTEP_TIMEOUT_MARK = "lockstep: no new message"
_PYTHONS = {"python", "python3", f"python3.{sys.version_info.minor}"}


def _resolve(path: str, base: Path | None) -> str:
    """``path`` from ``base`` when it is relative and exists there, else as given."""
    p = Path(path)
    if base is not None and not p.is_absolute() and (base / p).exists():
        return str((base / p).resolve())
    return path


class LockstepSim:
    """A ``sim_node`` in ``clock_mode`` lockstep and the nodes under test, on one domain.

    ``base_dir``: the folder relative paths are resolved from (the fixture passes the test
    file's folder); ``work_dir``: where the logs and the bag go.
    """

    def __init__(
        self,
        work_dir: Path,
        *,
        config_file: str | None = None,
        overrides: Sequence[str] = (),
        wait_for: Sequence[str] = (),
        duration_s: float = 0.0,
        params: Mapping[str, Any] | None = None,
        base_dir: Path | None = None,
        allow_lockstep_timeouts: bool = False,
    ) -> None:
        self.work_dir = Path(work_dir)
        self.base_dir = None if base_dir is None else Path(base_dir)
        self._lease = lease_domain()
        self.domain_id = self._lease.domain_id
        self.env = private_ros_env(self.domain_id)
        self.bag_dir = self.work_dir / "bags"
        self.allow_lockstep_timeouts = allow_lockstep_timeouts
        self.sim_params: dict[str, Any] = {
            "clock_mode": "lockstep",
            "duration_s": float(duration_s),
            "bag_dir": str(self.bag_dir),
            "lockstep_timeout_s": 30.0,
            **(params or {}),
        }
        if config_file:
            self.sim_params["config_file"] = _resolve(str(config_file), self.base_dir)
        if overrides:
            self.sim_params["overrides"] = list(overrides)
        if wait_for:
            self.sim_params["lockstep_wait_for"] = list(wait_for)
        self.sim: NodeProcess | None = None
        self.nodes: list[NodeProcess] = []

    def command(self, node: Sequence[str]) -> list[str]:
        """A command line as it will run: ``python``/``python3`` -> this interpreter; relative
        paths that exist in the test's folder -> absolute."""
        words = list(node)
        if words and words[0] in _PYTHONS:
            words[0] = sys.executable
        return [words[0], *(_resolve(w, self.base_dir) for w in words[1:])]

    def start_node(
        self, node: str | Sequence[str], params: Mapping[str, Any] | None = None
    ) -> NodeProcess:
        """Start a node under test (a packaged node's name or a command line)."""
        log = self.work_dir / f"node{len(self.nodes)}.log"
        command = node if isinstance(node, str) else self.command(node)
        proc = NodeProcess(command, params or {}, self.env, log, cwd=self.work_dir)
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

    def run(self, timeout_s: float = 300.0, *, check: bool = True) -> int:
        """Start ``sim_node`` and wait for it to end (``duration_s`` > 0); its exit code.

        Fails the test with the process's own error line when ``sim_node`` exits with a code
        other than 0 (``check`` False: returns it), when a node under test exits first, at the
        first lockstep timeout (unless ``allow_lockstep_timeouts``) and at ``timeout_s``."""
        if not self.sim_params["duration_s"] > 0.0:
            raise ValueError("run() needs duration_s > 0 (else use start() and ~/step)")
        sim = self.start()
        waited = 0.0
        while True:
            rc = sim.wait(0.5)
            if rc is not None:
                if rc != 0 and check:
                    pytest.fail(
                        f"sim_node exited with code {rc}: {error_line(sim.output())}\n"
                        f"(log {sim.log_path})",
                        pytrace=False,
                    )
                return rc
            waited += 0.5
            for node in self.nodes:
                if not node.running():
                    pytest.fail(
                        f"{node.name} exited with code {node.proc.returncode} during the run: "
                        f"{error_line(node.output())}\n(log {node.log_path}):\n"
                        f"{node.output()[-2000:]}",
                        pytrace=False,
                    )
            if not self.allow_lockstep_timeouts and self.lockstep_timeouts:
                pytest.fail(
                    f"lockstep timeout: sim_node stepped a period without an answer on "
                    f"{', '.join(self.sim_params.get('lockstep_wait_for', []))} within "
                    f"lockstep_timeout_s ({self.sim_params['lockstep_timeout_s']:g} s); "
                    f"the controller did not answer a sample:\n{sim.output()[-2000:]}",
                    pytrace=False,
                )
            if waited > timeout_s:
                pytest.fail(
                    f"sim_node did not end within {timeout_s} s:\n{sim.output()[-2000:]}",
                    pytrace=False,
                )

    @property
    def lockstep_timeouts(self) -> int:
        """How many synchronous waits ended at lockstep_timeout_s (0: every sample answered)."""
        return 0 if self.sim is None else self.sim.output().count(LOCKSTEP_TIMEOUT_MARK)

    def bag(self) -> Path:
        """The bag folder of the run."""
        folders = sorted(p for p in self.bag_dir.iterdir() if (p / "metadata.yaml").is_file())
        assert len(folders) == 1, f"expected one bag in {self.bag_dir}, found {folders}"
        return folders[0]

    def record(self) -> Any:
        """The run as an :class:`~drillstring_sim.analysis.loader.Record` (its fields:
        docs/controllers.md, "Testing your own controller")."""
        from drillstring_sim.analysis.loader import load_record

        return load_record(self.bag())

    def stop(self) -> None:
        """Stop every process (nodes under test first) and give the domain back."""
        for node in self.nodes:
            node.stop()
        if self.sim is not None:
            self.sim.stop()
        self._lease.release()


@pytest.fixture
def lockstep_sim(
    tmp_path: Path, request: pytest.FixtureRequest
) -> Iterator[Callable[..., LockstepSim]]:
    """Factory of :class:`LockstepSim` benches (keyword arguments as its constructor; relative
    paths from the requesting test file's folder)."""
    benches: list[LockstepSim] = []
    base = Path(str(request.path)).parent

    def _make(**kwargs: Any) -> LockstepSim:
        kwargs.setdefault("base_dir", base)
        bench = LockstepSim(tmp_path / f"bench{len(benches)}", **kwargs)
        bench.work_dir.mkdir(parents=True, exist_ok=True)
        benches.append(bench)
        return bench

    yield _make
    for bench in benches:
        bench.stop()

"""Shared test fixtures: DDS isolation for every test session, shm cleanup, a ROS probe node.

Every pytest session gets its own random ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
(set before anything imports rclpy, and inherited by the node subprocesses the tests start), so
parallel test runs and other engineers' nodes on this machine never see each other's traffic.
Fast DDS shared-memory files (/dev/shm/fastrtps_*) that appear during the session - left behind
by nodes the tests kill with SIGKILL - are removed at the end.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

# the lockstep_sim fixture of the package (drillstring_sim/testing.py), used by test_hil.py
pytest_plugins = ["drillstring_sim.testing"]

# Domain IDs 0..101 are the portable range (port arithmetic); 0 is everyone's default. The
# session's domain is leased (a lock file held until the session ends), so that no bench of
# the lockstep_sim fixture or the hil runner, here or in another session, takes it meanwhile.
from drillstring_sim.hil.processes import lease_domain  # noqa: E402 (no ROS import)

_SESSION_DOMAIN = lease_domain()
os.environ["ROS_DOMAIN_ID"] = str(_SESSION_DOMAIN.domain_id)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_STATIC_PEERS", None)
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")

REPO_ROOT = Path(__file__).resolve().parents[1]
SHM_DIR = Path("/dev/shm")


def _shm_files() -> set[Path]:
    try:
        return {p for p in SHM_DIR.iterdir() if p.name.startswith(("fastrtps_", "sem.fastrtps_"))}
    except OSError:
        return set()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _shm_in_use() -> set[Path]:
    """Shared-memory files some live process has open or mapped (another session's nodes)."""
    used: set[Path] = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            for fd in (proc / "fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("/dev/shm/"):
                    used.add(Path(target))
            for line in (proc / "maps").read_text().splitlines():
                if "/dev/shm/" in line:
                    used.add(Path(line[line.index("/dev/shm/") :].split(" (")[0]))
        except OSError:
            continue
    return used


@pytest.fixture(scope="session", autouse=True)
def _fastdds_shm_cleanup() -> Iterator[None]:
    """Remove the Fast DDS shm files created during this session whose owner is gone.

    Only files that did not exist when the session began and that no live process has open
    or mapped are touched (other sessions' running nodes keep theirs); the node fixtures stop
    this session's nodes first.
    """
    before = _shm_files()
    yield
    for path in sorted(_shm_files() - before - _shm_in_use()):
        try:
            path.unlink()
        except OSError:
            pass


@pytest.fixture(scope="session")
def ros_env() -> dict[str, str]:
    """Environment for node subprocesses: this session's DDS isolation, the repo importable."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO_ROOT), env.get("PYTHONPATH", "")) if p)
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    return env


class NodeProcess:
    """A ``sim_node`` subprocess (the production entry point, node/launch.py) with its output
    captured to files."""

    def __init__(self, args: list[str], env: dict[str, str], cwd: Path) -> None:
        self.out_path = cwd / "node.stdout"
        self.err_path = cwd / "node.stderr"
        self._out = self.out_path.open("wb")
        self._err = self.err_path.open("wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "drillstring_sim.node.launch", *args],
            env=env,
            cwd=cwd,
            stdout=self._out,
            stderr=self._err,
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def output(self) -> str:
        """stdout + stderr so far."""
        if not self._out.closed:
            self._out.flush()
            self._err.flush()
        return self.out_path.read_text(errors="replace") + self.err_path.read_text(errors="replace")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 20.0) -> int:
        """Send ``sig`` and wait; returns the exit code (kills after ``timeout``)."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(5)
            raise AssertionError(
                f"node did not exit within {timeout} s of signal {sig}:\n{self.output()[-3000:]}"
            ) from None
        finally:
            self._out.close()
            self._err.close()
        return rc


@pytest.fixture
def start_node(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """Start ``sim_node`` with the given ``--ros-args`` list; every node is stopped at the end."""
    started: list[NodeProcess] = []

    def _start(*ros_args: str, cwd: Path | None = None) -> NodeProcess:
        node = NodeProcess(["--ros-args", *ros_args], ros_env, cwd or tmp_path)
        started.append(node)
        return node

    yield _start
    for node in started:
        if node.proc.poll() is None:
            node.proc.kill()
            node.proc.wait(10)


@pytest.fixture(scope="session")
def rclpy_context() -> Iterator[Any]:
    """An initialised rclpy context for probe nodes in the test process."""
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    yield ctx
    rclpy.shutdown(context=ctx)


def wait_for(predicate: Callable[[], bool], timeout: float, spin: Callable[[], None]) -> bool:
    """Spin until ``predicate()`` or ``timeout`` seconds; returns the predicate's last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        spin()
    return predicate()

"""Node processes on a private DDS domain: what the scenario runner and the test fixture start.

Each bench leases a ``ROS_DOMAIN_ID`` (:func:`lease_domain`: 1..101, the portable range, never
the domain of this process's own environment, held with a lock file so that no other bench of
this machine that leases one, in this process or another, gets the same while it runs) and
sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, so that its nodes see nothing of other
benches, other users' nodes or the network. Nodes run as ``python -m`` of the package with this
interpreter (no dependence on PATH or a sourced ROS install).
"""

from __future__ import annotations

import fcntl
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "NODE_MODULES",
    "DomainLease",
    "NodeProcess",
    "error_line",
    "lease_domain",
    "private_ros_env",
    "ros_param_args",
]

# node name -> argv after the interpreter (python -m ...)
NODE_MODULES: dict[str, list[str]] = {
    "sim_node": ["-m", "drillstring_sim.node.launch"],  # the production entry point
    "softtorque_node": ["-m", "drillstring_sim.node.controllers", "softtorque_node"],
    "ahc_node": ["-m", "drillstring_sim.node.controllers", "ahc_node"],
    "autodriller_node": ["-m", "drillstring_sim.node.autodriller_node"],
    "example_controller": ["-m", "drillstring_sim.node.example_controller"],
}


DOMAIN_IDS = range(1, 102)  # the portable range (Fast DDS port arithmetic); 0: everyone's
DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / "drillstring_sim-dds-domains"


class DomainLease:
    """A DDS domain ID held by one bench (an exclusive lock on ``DOMAIN_LOCK_DIR/<id>.lock``,
    released by :meth:`release` or when the process ends)."""

    def __init__(self, domain_id: int, handle: Any) -> None:
        self.domain_id = domain_id
        self._handle = handle

    def release(self) -> None:
        """Give the domain back."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def lease_domain(exclude: Sequence[int] = ()) -> DomainLease:
    """A domain ID no other leaseholder of this machine holds, neither ``exclude`` nor this
    process's own ``ROS_DOMAIN_ID`` (a test session's, tests/conftest.py), tried in random
    order; RuntimeError when all are taken."""
    own = os.environ.get("ROS_DOMAIN_ID", "")
    skip = set(exclude) | ({int(own)} if own.isdigit() else set())
    ids = [i for i in DOMAIN_IDS if i not in skip]
    random.SystemRandom().shuffle(ids)
    DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
    for domain_id in ids:
        handle = (DOMAIN_LOCK_DIR / f"{domain_id}.lock").open("a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return DomainLease(domain_id, handle)
    raise RuntimeError(f"every DDS domain of {DOMAIN_IDS} is leased (see {DOMAIN_LOCK_DIR})")


def error_line(text: str) -> str:
    """The line of a node's output that says why it stopped: the last one that names an
    error (``sim_node: error: ...``, rclpy's ``[ERROR]``, an exception's last line), else the
    last line; ``(no output)`` for none."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for line in reversed(lines):
        if re.search(r"error|exception|fatal", line, re.IGNORECASE):
            return line
    return lines[-1] if lines else "(no output)"


def private_ros_env(domain_id: int | None = None, base: Mapping[str, str] | None = None) -> dict:
    """A copy of ``base`` (default os.environ) on a private, localhost-only DDS domain."""
    env = dict(os.environ if base is None else base)
    if domain_id is None:
        domain_id = random.SystemRandom().randint(1, 101)
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    return env


def _param_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_param_text(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def ros_param_args(params: Mapping[str, Any]) -> list[str]:
    """``-p name:=value`` pairs (lists as ``[a,b]``, floats with a decimal point)."""
    args: list[str] = []
    for name, value in params.items():
        args += ["-p", f"{name}:={_param_text(value)}"]
    return args


class NodeProcess:
    """One node subprocess, its stdout and stderr in ``log_path``.

    ``node``: a name of :data:`NODE_MODULES`, or the command line of any node (``[python,
    my_node.py]``); ``params`` are passed as ``--ros-args -p name:=value``.
    """

    def __init__(
        self,
        node: str | Sequence[str],
        params: Mapping[str, Any],
        env: Mapping[str, str],
        log_path: Path,
        cwd: Path | None = None,
        extra_ros_args: Sequence[str] = (),
    ) -> None:
        if isinstance(node, str):
            if node not in NODE_MODULES:
                raise ValueError(f"unknown node {node!r}; known: {', '.join(NODE_MODULES)}")
            command = [sys.executable, *NODE_MODULES[node]]
            self.name = node
        else:  # a user's own node: its command line, the ROS arguments appended
            command = list(node)
            self.name = Path(command[-1]).name
        self.log_path = Path(log_path)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log = self.log_path.open("wb")
        argv = [*command, "--ros-args", *ros_param_args(params)]
        self.proc = subprocess.Popen(
            [*argv, *extra_ros_args],
            env=dict(env),
            cwd=cwd,
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    @property
    def pid(self) -> int:
        return self.proc.pid

    def running(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        """What the node has written so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors="replace")

    def wait(self, timeout_s: float) -> int | None:
        """Wait for the node to end by itself; its exit code, or None at the timeout."""
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self, timeout_s: float = 20.0) -> int:
        """SIGINT, then SIGKILL after ``timeout_s``; the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            deadline = time.monotonic() + timeout_s
            while self.proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            if self.proc.poll() is None:
                self.proc.kill()
        rc = self.proc.wait(10)
        self._log.close()
        return rc

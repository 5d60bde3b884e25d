"""Start-up time of the live node (``drillstring-sim bench --startup [--prefix VENV]``).

Times, from the spawn of ``ros2 run drillstring_sim sim_node`` (or, where the prefix has no
``ros2`` command, its ``sim_node`` console script) to the arrival of the first ``/wob`` message at
a probe node in this process:

- ``first_start_s``: the first start after an install: the compiled-kernel cache of the
  installed package (numba, see ``drillstring_sim/model/_jit.py``) is removed first, so the
  kernels are compiled (or, with ``--keep-cache``, taken as found);
- ``cached_start_s``: the median of the following starts, which load the kernels from the cache.

Each start runs in a namespace of its own on a random DDS domain restricted to localhost (UDP),
without recording, and is stopped with SIGINT to its process group. A start whose ``wob`` the
probe never sees (discovery, on a loaded machine) is timed again once with a new probe
(``retries``). The default prefix is this Python's (``sys.prefix``);
point ``--prefix`` at a venv with a regular install to time what a user gets.
"""

from __future__ import annotations

import os
import random
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any


class StartupBenchmarkError(RuntimeError):
    """The node did not start, or did not publish /wob in time."""


def node_command(prefix: Path) -> list[str]:
    """How a user starts the node from ``prefix``: ``ros2 run`` when there, else ``sim_node``."""
    ros2 = prefix / "bin" / "ros2"
    if ros2.exists() and (prefix / "lib" / "drillstring_sim" / "sim_node").exists():
        return [str(ros2), "run", "drillstring_sim", "sim_node"]
    script = prefix / "bin" / "sim_node"
    if script.exists():
        return [str(script)]
    raise StartupBenchmarkError(
        f"no ros2 nor sim_node under {prefix}/bin: is the package installed?"
    )


def kernel_cache_files(prefix: Path) -> list[Path]:
    """The numba cache files (``*.nbi``, ``*.nbc``) of the package as installed in ``prefix``,
    wherever that install keeps them (next to the sources, or the fallback cache folder)."""
    code = (
        "import drillstring_sim.model._jit as j; print(j.package_dir()); print(j.cache_dir() or '')"
    )
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run(  # outside any source tree: the installed package is imported
        [str(prefix / "bin" / "python"), "-c", code],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tempfile.gettempdir(),
        env=env,
    )
    if r.returncode != 0:
        raise StartupBenchmarkError(f"cannot import drillstring_sim from {prefix}: {r.stderr}")
    files: list[Path] = []
    for folder in filter(None, r.stdout.splitlines()):
        root = Path(folder)
        if root.is_dir():
            files += [p for p in root.rglob("*") if p.suffix in (".nbi", ".nbc")]
    return files


class _WobProbe:
    """A probe node on ``domain``: the monotonic arrival time of the first message of the topic
    it watches (one probe for every start, so that its own discovery is not timed)."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from std_msgs.msg import Float64

        self._Float64 = Float64
        self.context = Context()
        rclpy.init(
            context=self.context,
            domain_id=domain,
            signal_handler_options=rclpy.signals.SignalHandlerOptions.NO,
        )
        self.node = Node("drillstring_sim_startup_probe", context=self.context)
        self.first: float | None = None
        self._sub: Any = None
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def watch(self, topic: str) -> None:
        """Forget the last arrival and subscribe to ``topic`` instead."""
        if self._sub is not None:
            self.node.destroy_subscription(self._sub)
        self.first = None
        self._sub = self.node.create_subscription(self._Float64, topic, self._on_msg, 10)

    def _on_msg(self, msg: Any) -> None:
        if self.first is None:
            self.first = time.monotonic()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        import rclpy

        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def time_one_start(
    command: list[str], probe: _WobProbe, domain: int, run: int, timeout_s: float = 120.0
) -> float:
    """Seconds from spawning ``command`` to the first ``wob`` at ``probe`` (one start, in a
    namespace of its own: no other node on the domain can answer for it)."""
    namespace = f"/startup_bench_{os.getpid()}_{run}"
    probe.watch(f"{namespace}/wob")
    time.sleep(0.2)  # the subscription is announced before the node starts
    with tempfile.TemporaryDirectory(prefix="drillstring_startup_") as tmp:
        env = dict(
            os.environ,
            ROS_DOMAIN_ID=str(domain),
            ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
            ROS_LOG_DIR=str(Path(tmp) / "log"),
        )
        env.pop("PYTHONPATH", None)  # the prefix's install, not a source tree
        log_path = Path(tmp) / "node.log"
        with log_path.open("wb") as log:
            t0 = time.monotonic()
            proc = subprocess.Popen(
                [*command, "--ros-args", "-r", f"__ns:={namespace}", "-p", "record:=false"],
                env=env,
                cwd=tmp,
                stdout=log,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
            try:
                deadline = t0 + timeout_s
                while probe.first is None and proc.poll() is None:
                    if time.monotonic() > deadline:
                        break
                    time.sleep(0.005)
                first = probe.first
            finally:
                if proc.poll() is None:
                    os.killpg(proc.pid, signal.SIGINT)
                    try:
                        proc.wait(20)
                    except subprocess.TimeoutExpired:
                        os.killpg(proc.pid, signal.SIGKILL)
                        proc.wait(5)
        if first is None:
            tail = log_path.read_text(errors="replace")[-2000:]
            raise StartupBenchmarkError(f"no wob within {timeout_s} s of start:\n{tail}")
        return first - t0


def run_startup_benchmark(
    prefix: Path | None = None, runs: int = 5, keep_cache: bool = False, timeout_s: float = 60.0
) -> dict[str, Any]:
    """First start (after removing the kernel cache) and ``runs`` cached starts, in seconds."""
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs!r}")
    root = Path(sys.prefix if prefix is None else prefix).resolve()
    command = node_command(root)
    # the probe (this process) and the nodes discover each other on localhost only, over UDP
    # (shared-memory segments left by killed processes can stall discovery on a shared machine)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
    removed = 0
    retries = 0

    def clear_cache() -> int:
        files = [] if keep_cache else kernel_cache_files(root)
        for path in files:
            path.unlink(missing_ok=True)
        return len(files)

    def start(run: int, cold: bool) -> float:
        # A probe that never sees a node started after it happens now and then on a loaded
        # machine (discovery); then the start is timed again with a new probe and domain.
        nonlocal retries, removed
        for attempt in range(2):
            if cold:
                removed += clear_cache()
            # Linux's upper domain ids: the tests and other tools take 1-101
            domain = random.SystemRandom().randint(102, 232)
            probe = _WobProbe(domain)
            try:
                return time_one_start(command, probe, domain, run, timeout_s)
            except StartupBenchmarkError:
                if attempt == 1:
                    raise
                retries += 1
            finally:
                probe.close()
        raise AssertionError("unreachable")

    first = start(0, cold=True)
    cached = [start(k, cold=False) for k in range(1, runs + 1)]
    return {
        "prefix": str(root),
        "command": " ".join([Path(command[0]).name, *command[1:]]),
        "cache_files_removed": removed,
        "first_start_s": round(first, 3),
        "cached_start_s": round(statistics.median(cached), 3),
        "cached_start_min_s": round(min(cached), 3),
        "cached_starts_s": [round(c, 3) for c in cached],
        "retries": retries,
    }


def which_prefix(path: str | None) -> Path | None:
    """``--prefix`` as a Path (a venv folder, or a ``bin/python`` inside one)."""
    if path is None:
        return None
    p = Path(path)
    if p.is_file():
        p = p.parent.parent
    if not (p / "bin").is_dir():
        raise StartupBenchmarkError(f"--prefix {path!r}: no bin/ folder (expected a venv)")
    return p

"""The real ROS 2 command line (ros2cli-kit) against a regular install of the package.

``ros2_venv`` (session fixture) gives a venv with a regular (non-editable) ``pip install`` of
this package, as a user gets it, plus the kit's ``ros2`` and ``ros2 launch`` (../shared/ros2cli-kit,
or $DRILLSTRING_SIM_ROS2CLI_KIT). It lives under ``.test-venvs/`` (gitignored) and is reused:

- the venv and the dependencies are made again only when the packaging files, the Python or the
  kit change (pip's cache makes that 1-3 min);
- the package alone is reinstalled (``--no-deps``, seconds) when any of its files changed.

Tests skip with the reason where the kit is absent. ``ros2`` (function fixture; or
``Ros2(venv, isolated_env(venv, tmp), tmp)`` for a wider scope) is a :class:`Ros2` bound to a
DDS-isolated environment: this session's random ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE=
LOCALHOST, ROS_LOG_DIR in a temp dir; ``ros2 daemon stop`` runs at the end; nodes it started are
stopped through their process group with SIGINT. A feature the node has is required, never
skipped on (:meth:`Ros2.require_service` and :meth:`Ros2.require_parameter` fail). A test is a
few lines, e.g. (the fixtures imported into the test module:
``from ros2cli_kit import SPIN_TIME, ros2, ros2_venv  # noqa: F401``, and ``pytest.mark.slow``)::

    def test_step(ros2):
        ros2.start("run", "drillstring_sim", "sim_node", "--ros-args", "-p", "clock_mode:=lockstep")
        ros2.wait_for(("service", "list", "--no-daemon", *SPIN_TIME), r"^/sim_node/step$", 60)
        r = ros2.run("service", "call", "/sim_node/step", "std_srvs/srv/Trigger")
        assert "success=True" in r.stdout
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = "drillstring_sim"
VENVS = REPO / ".test-venvs"
KIT_ENV = "DRILLSTRING_SIM_ROS2CLI_KIT"
# what a regular install is built from (the same list as tests/test_colcon.py)
SOURCE_ITEMS = (
    "setup.py",
    "setup.cfg",
    "package.xml",
    "README.md",
    "resource",
    "config",
    "launch",
    PKG,
)
PACKAGING_FILES = ("setup.py", "setup.cfg", "package.xml")
VENV_TIMEOUT_S = 900.0  # creating the venv: pip from its cache, or from PyPI
REINSTALL_TIMEOUT_S = 300.0
# The CLI's discovery defaults are shorter than discovery on 2 busy cores (kit README).
SPIN_TIME = ("--spin-time", "3")
PARAM_TIMEOUT = ("--timeout", "5")
PARAM_ATTEMPT_S = 12.0  # one `ros2 param get/set --timeout 5`: CLI start + 5 s + the answer


def kit_dir() -> Path | None:
    """The ros2cli-kit folder: $DRILLSTRING_SIM_ROS2CLI_KIT, else ../shared/ros2cli-kit."""
    env = os.environ.get(KIT_ENV)
    path = Path(env) if env else REPO.parent / "shared" / "ros2cli-kit"
    return path if (path / "install.sh").is_file() and (path / "wheels").is_dir() else None


def _digest(paths: list[Path], extra: str = "") -> str:
    h = hashlib.sha256(extra.encode())
    for path in sorted(paths):
        h.update(str(path.relative_to(REPO) if path.is_relative_to(REPO) else path).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _files(items: tuple[str, ...]) -> list[Path]:
    files: list[Path] = []
    for item in items:
        path = REPO / item
        if path.is_dir():
            files += [
                p
                for p in path.rglob("*")
                if p.is_file() and "__pycache__" not in p.parts and p.suffix not in (".pyc",)
            ]
        elif path.is_file():
            files.append(path)
    return files


def _run(cmd: list[str], timeout: float, cwd: Path | None = None) -> None:
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(
            f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout[-3000:]}{r.stderr[-3000:]}"
        )


def _copy_sources(dest: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc")
    dest.mkdir(parents=True)
    for item in SOURCE_ITEMS:
        path = REPO / item
        if path.is_dir():
            shutil.copytree(path, dest / item, ignore=ignore)
        elif path.is_file():
            shutil.copy2(path, dest / item)


@dataclass(frozen=True)
class KitVenv:
    """A venv with the package installed regularly and the kit's ``ros2``."""

    path: Path
    reinstalled: bool  # the package was (re)installed in this session: its first start compiles

    @property
    def ros2(self) -> Path:
        return self.path / "bin" / "ros2"

    @property
    def python(self) -> Path:
        return self.path / "bin" / "python"


def build_kit_venv(kit: Path, root: Path = VENVS) -> KitVenv:
    """Make or reuse ``root/ros2cli`` (see the module docstring); bounded in time."""
    venv = root / "ros2cli"
    base_key = _digest(
        [REPO / f for f in PACKAGING_FILES] + sorted((kit / "wheels").glob("*.whl")),
        extra=f"{sys.version}|{kit / 'install.sh'}",
    )
    pkg_key = _digest(_files(SOURCE_ITEMS))
    base_stamp, pkg_stamp = venv / ".base-key", venv / ".package-key"
    if not (base_stamp.is_file() and base_stamp.read_text() == base_key):
        shutil.rmtree(venv, ignore_errors=True)
        root.mkdir(parents=True, exist_ok=True)
        _run([sys.executable, "-m", "venv", str(venv)], 120)
        src = root / "src-base"
        shutil.rmtree(src, ignore_errors=True)
        _copy_sources(src)
        pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--no-input"]
        _run([*pip, str(src)], VENV_TIMEOUT_S)
        shutil.rmtree(src, ignore_errors=True)
        _run(["bash", str(kit / "install.sh"), str(venv)], 300)
        base_stamp.write_text(base_key)
        pkg_stamp.write_text(pkg_key)
        return KitVenv(venv, reinstalled=True)
    if pkg_stamp.is_file() and pkg_stamp.read_text() == pkg_key:
        return KitVenv(venv, reinstalled=False)
    src = root / "src-package"
    shutil.rmtree(src, ignore_errors=True)
    _copy_sources(src)
    pip = [str(venv / "bin" / "python"), "-m", "pip", "install", "-q", "--no-input"]
    _run([*pip, "--no-deps", "--force-reinstall", str(src)], REINSTALL_TIMEOUT_S)
    shutil.rmtree(src, ignore_errors=True)
    pkg_stamp.write_text(pkg_key)
    return KitVenv(venv, reinstalled=True)


@pytest.fixture(scope="session")
def ros2_venv() -> KitVenv:
    """The test venv (made or reused); skips where the kit is absent."""
    kit = kit_dir()
    if kit is None:
        pytest.skip(
            f"ros2cli-kit not found (../shared/ros2cli-kit or ${KIT_ENV}): the real ros2 CLI "
            "tests need it"
        )
    return build_kit_venv(kit)


# -- running the CLI -----------------------------------------------------------------------------


class Ros2:
    """``ros2 ...`` of the test venv in an isolated environment, with polling helpers."""

    def __init__(self, venv: KitVenv, env: dict[str, str], cwd: Path) -> None:
        self.venv = venv
        self.env = env
        self.cwd = cwd
        self._started: list[tuple[subprocess.Popen, object]] = []

    def run(self, *args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
        """``ros2 ARGS`` to completion (stdout and stderr as text); a command still running
        after ``timeout`` s is killed and returns code -9 with what it printed."""
        try:
            return subprocess.run(
                [str(self.venv.ros2), *args],
                env=self.env,
                cwd=self.cwd,
                capture_output=True,
                text=True,
                timeout=timeout,
            )
        except subprocess.TimeoutExpired as exc:

            def text(b: bytes | str | None) -> str:
                return b.decode(errors="replace") if isinstance(b, bytes) else (b or "")

            return subprocess.CompletedProcess(exc.cmd, -9, text(exc.stdout), text(exc.stderr))

    def wait_for(
        self,
        args: tuple[str, ...],
        pattern: str,
        deadline_s: float = 60.0,
        attempt_timeout_s: float = 25.0,
    ) -> str:
        """Re-run ``ros2 ARGS`` until its output matches ``pattern``; returns that output
        (stdout, then stderr: ``ros2 param set`` prints a refusal on stderr).

        Discovery takes 0.02-3 s (kit README), and on a loaded machine a new participant now
        and then does not discover the node for many seconds; a service client (param
        get/set, service call) that sends its request right after discovery may never get the
        response (the server has not matched its response reader yet) and the CLI then waits
        for ever. So each attempt is a new CLI process, bounded by ``attempt_timeout_s``.
        """
        end = time.monotonic() + deadline_s
        while True:
            r = self.run(*args, timeout=min(attempt_timeout_s, max(end - time.monotonic(), 1.0)))
            output = r.stdout + r.stderr
            if re.search(pattern, output, re.M):
                return output
            if time.monotonic() > end:
                raise AssertionError(
                    f"ros2 {' '.join(args)}: no {pattern!r} within {deadline_s} s in:\n"
                    f"{r.stdout[-2000:]}{r.stderr[-2000:]}{self.logs()}"
                )
            time.sleep(0.3)

    def echo_once(self, topic: str, msg_type: str, *extra: str, deadline_s: float = 60.0) -> str:
        """``ros2 topic echo --once TOPIC TYPE``: the first message received (as printed)."""
        args = ("topic", "echo", "--once", "--no-daemon", topic, msg_type, *extra)
        return self.wait_for(args, r"\S", deadline_s)

    def param_get(self, node: str, name: str, deadline_s: float = 60.0) -> str:
        """``ros2 param get NODE NAME``: e.g. 'Double value is: 100.0'."""
        args = ("param", "get", node, name, "--no-daemon", *PARAM_TIMEOUT)
        return self.wait_for(args, r"values? (is|are): ", deadline_s, PARAM_ATTEMPT_S).strip()

    def param_set(self, node: str, name: str, value: str, deadline_s: float = 60.0) -> str:
        """``ros2 param set NODE NAME VALUE``: 'Set parameter successful' or the failure."""
        args = ("param", "set", node, name, value, "--no-daemon", *PARAM_TIMEOUT)
        pattern = r"^(Set parameter successful|Setting parameter failed)"
        return self.wait_for(args, pattern, deadline_s, PARAM_ATTEMPT_S).strip()

    def call(self, service: str, srv_type: str, *request: str, deadline_s: float = 60.0) -> str:
        """``ros2 service call SERVICE TYPE [REQUEST]``: the printed response. An attempt that
        timed out may have been served (its response lost): a test of a non-idempotent service
        must allow for that."""
        args = ("service", "call", service, srv_type, *request)
        return self.wait_for(args, r"^response:", deadline_s, attempt_timeout_s=20.0)

    def start(self, *args: str, log_name: str = "ros2") -> subprocess.Popen:
        """``ros2 ARGS`` in the background, in its own session (its process group is signalled
        at the end: ``ros2 run`` does not forward signals to the node)."""
        log = (self.cwd / f"{log_name}.log").open("wb")
        proc = subprocess.Popen(
            [str(self.venv.ros2), *args],
            env=self.env,
            cwd=self.cwd,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        self._started.append((proc, log))
        return proc

    def logs(self) -> str:
        """The output of every started process so far (for assertion messages)."""
        text = []
        for path in sorted(self.cwd.glob("*.log")):
            text.append(f"\n--- {path.name}:\n{path.read_text(errors='replace')[-3000:]}")
        return "".join(text)

    def interrupt(self, proc: subprocess.Popen, group: bool = True, timeout: float = 20.0) -> int:
        """SIGINT (to the process group, or to ``ros2 launch`` alone) and wait: the exit code."""
        if proc.poll() is None:
            if group:
                os.killpg(proc.pid, signal.SIGINT)
            else:
                proc.send_signal(signal.SIGINT)
        try:
            return proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
            raise AssertionError(f"no exit within {timeout} s of SIGINT:{self.logs()}") from None

    def hz(self, topic: str, seconds: float = 6.0, attempts: int = 3) -> list[float]:
        """The 'average rate' lines of ``ros2 topic hz TOPIC`` run for ``seconds`` (bounded;
        again, up to ``attempts`` times, when it printed none: discovery)."""
        for _ in range(attempts):
            rates = self._hz_once(topic, seconds)
            if rates:
                return rates
        return []

    def _hz_once(self, topic: str, seconds: float) -> list[float]:
        proc = subprocess.Popen(
            [str(self.venv.ros2), "topic", "hz", topic],
            env=self.env,
            cwd=self.cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            start_new_session=True,
        )
        time.sleep(seconds)
        os.killpg(proc.pid, signal.SIGINT)
        try:
            out = proc.communicate(timeout=10)[0]
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out = proc.communicate()[0]
        return [float(r) for r in re.findall(r"average rate: ([0-9.]+)", out)]

    def services(self, node: str = "/sim_node") -> set[str]:
        """``ros2 service list`` once ``node`` is discovered (its parameter services listed)."""
        args = ("service", "list", "--no-daemon", *SPIN_TIME)
        out = self.wait_for(args, rf"^{re.escape(node)}/get_parameters$")
        return {line.strip() for line in out.splitlines() if line.strip()}

    def has_parameter(self, node: str, name: str) -> bool:
        """Whether ``node`` declares ``name`` (``ros2 param list``, once the node is found:
        every node has use_sim_time)."""
        args = ("param", "list", node, "--no-daemon", *SPIN_TIME)
        out = self.wait_for(args, r"^\s*use_sim_time$")
        return name in {line.strip() for line in out.splitlines()}

    def require_service(self, name: str, node: str = "/sim_node") -> None:
        """Fail (with the services found) when the running ``node`` offers no service ``name``:
        the node has it, so its absence is a regression, not a reason to skip."""
        found = self.services(node)
        assert name in found, f"{node} offers no {name}; services: {sorted(found)}"

    def require_parameter(self, node: str, name: str) -> None:
        """Fail when the running node does not declare ``name`` (a regression)."""
        assert self.has_parameter(node, name), f"{node} has no parameter {name!r}"

    def close(self) -> None:
        """Stop what was started (process group, SIGINT, then SIGKILL) and the daemon."""
        for proc, log in self._started:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGINT)
                    proc.wait(15)
                except (subprocess.TimeoutExpired, ProcessLookupError):
                    try:
                        os.killpg(proc.pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
                    proc.wait(10)
            log.close()  # type: ignore[attr-defined]
        # verbs without --no-daemon (service call/type) spawn a daemon for this domain
        self.run("daemon", "stop", timeout=30)


def isolated_env(venv: KitVenv, tmp: Path) -> dict[str, str]:
    """The environment of the CLI and its nodes: this session's random ROS_DOMAIN_ID
    (conftest.py), localhost discovery, logs under ``tmp``, the venv's bin first, no source
    tree on PYTHONPATH (the installed package runs)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    # Fast DDS's default transports (shared memory + UDP): with UDPv4 alone a new CLI
    # participant missed the node ("Node not found") in about 1 of 3 tries here.
    for name in ("ROS_STATIC_PEERS", "AMENT_PREFIX_PATH", "FASTDDS_BUILTIN_TRANSPORTS"):
        env.pop(name, None)
    env.update(
        ROS_DOMAIN_ID=os.environ["ROS_DOMAIN_ID"],
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(tmp / "ros_log"),
        PYTHONUNBUFFERED="1",
        RCUTILS_LOGGING_BUFFERED_STREAM="0",
        PATH=f"{venv.path / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
    )
    return env


@pytest.fixture
def ros2(ros2_venv: KitVenv, tmp_path: Path) -> Iterator[Ros2]:
    """A :class:`Ros2` for one test (``Ros2.close`` stops its nodes and the daemon)."""
    cli = Ros2(ros2_venv, isolated_env(ros2_venv, tmp_path), tmp_path)
    yield cli
    cli.close()

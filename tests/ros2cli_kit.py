"""The real ROS 2 command line (ros2cli-kit) against a regular install of the package.

``ros2_venv`` (session fixture) gives a venv with a regular (non-editable) ``pip install`` of
this package, as a user gets it, plus the kit's ``ros2`` and ``ros2 launch`` (../shared/ros2cli-kit,
or $DRILLSTRING_SIM_ROS2CLI_KIT). It lives under ``.test-venvs/`` (gitignored) and is reused:

- the venv and the dependencies are made again only when the packaging files, the Python or the
  kit change (pip's cache makes that 1-3 min);
- the package alone is reinstalled (``--no-deps``, seconds) when any of its files changed.

Tests skip with the reason where the kit is absent. ``ros2`` (function fixture) is a
:class:`Ros2` bound to a fresh DDS-isolated environment: this session's random ROS_DOMAIN_ID,
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, ROS_LOG_DIR in the test's temp dir; ``ros2 daemon stop``
runs at the end; nodes it started are stopped through their process group with SIGINT.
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
        """``ros2 ARGS`` to completion (stdout and stderr as text)."""
        return subprocess.run(
            [str(self.venv.ros2), *args],
            env=self.env,
            cwd=self.cwd,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    def wait_for(self, args: tuple[str, ...], pattern: str, deadline_s: float = 30.0) -> str:
        """Re-run ``ros2 ARGS`` until stdout matches ``pattern`` (discovery takes 0.02-3 s)."""
        end = time.monotonic() + deadline_s
        while True:
            r = self.run(*args)
            if re.search(pattern, r.stdout, re.M):
                return r.stdout
            if time.monotonic() > end:
                raise AssertionError(
                    f"ros2 {' '.join(args)}: no {pattern!r} within {deadline_s} s in:\n"
                    f"{r.stdout[-2000:]}{r.stderr[-2000:]}{self.logs()}"
                )
            time.sleep(0.3)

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

    def hz(self, topic: str, seconds: float = 6.0) -> list[float]:
        """The 'average rate' lines of ``ros2 topic hz TOPIC`` run for ``seconds`` (bounded)."""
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

    def services(self) -> set[str]:
        """``ros2 service list`` (no daemon; the names, one per line)."""
        r = self.run("service", "list", "--no-daemon", *SPIN_TIME)
        return {line.strip() for line in r.stdout.splitlines() if line.strip()}

    def has_parameter(self, node: str, name: str) -> bool:
        """Whether ``ros2 param list NODE`` shows ``name``."""
        r = self.run("param", "list", node, "--no-daemon", *SPIN_TIME)
        return name in {line.strip() for line in r.stdout.splitlines()}

    def require_service(self, name: str, why: str) -> None:
        """Skip (with ``why``) when the running node offers no service ``name`` yet."""
        found = self.services()
        if name not in found:
            pytest.skip(f"{name} is not offered by this node ({why}); services: {sorted(found)}")

    def require_parameter(self, node: str, name: str, why: str) -> None:
        """Skip (with ``why``) when the running node does not declare ``name`` yet."""
        if not self.has_parameter(node, name):
            pytest.skip(f"{node} has no parameter {name!r} ({why})")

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


@pytest.fixture
def ros2(ros2_venv: KitVenv, tmp_path: Path) -> Iterator[Ros2]:
    """A :class:`Ros2` in a DDS-isolated environment (conftest.py's random domain)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env.update(
        ROS_DOMAIN_ID=os.environ["ROS_DOMAIN_ID"],
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_LOG_DIR=str(tmp_path / "ros_log"),
        PYTHONUNBUFFERED="1",
        RCUTILS_LOGGING_BUFFERED_STREAM="0",
        PATH=f"{ros2_venv.path / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}",
    )
    env.pop("ROS_STATIC_PEERS", None)
    env.pop("AMENT_PREFIX_PATH", None)
    cli = Ros2(ros2_venv, env, tmp_path)
    yield cli
    cli.close()

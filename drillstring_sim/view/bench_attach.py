"""The dashboard attached to a benchmarked node: ``drillstring-sim bench --node --dashboard``.

:class:`DashboardAttachment` starts ``drillstring-sim dashboard`` (port 0, on the node's DDS
domain) once the node publishes and, unless ``browser=False``, a headless Chromium (Debian's
``chromium``, driven by Playwright) showing the page, as a user watching it would. Over the
benchmark's measurement window it measures the CPU of the dashboard process and of the browser's
processes (utime + stime from /proc, as the node's), the page's refresh rate (the page
acknowledges each refresh it has painted: view/app.py) and its chart frames; the page load time
is from navigation to the first values shown. The node's own figures (jitter, CPU) come from
the benchmark as without it, so two runs, with and without ``--dashboard``, compare them.
"""

from __future__ import annotations

import os
import re
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

CHROMIUM_ARGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)
START_TIMEOUT_S = 120.0


def _stat(pid: int) -> tuple[int, float] | None:
    """(parent pid, utime + stime in s) of a live process, None if gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2 :].split()
    return int(fields[1]), (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _all_stats() -> dict[int, tuple[int, float]]:
    stats = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            st = _stat(int(entry.name))
            if st is not None:
                stats[int(entry.name)] = st
    return stats


def _tree(root: int, stats: dict[int, tuple[int, float]] | None = None) -> list[int]:
    """A process and its live descendants."""
    stats = _all_stats() if stats is None else stats
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        if pid in out or pid not in stats:
            continue
        out.append(pid)
        todo.extend(p for p, (ppid, _) in stats.items() if ppid == pid)
    return out


def tree_cpu_seconds(root: int) -> float:
    """CPU seconds of a process and of its live descendants."""
    stats = _all_stats()
    return sum(stats[pid][1] for pid in _tree(root, stats))


class DashboardAttachment:
    """See the module docstring: ``start(env, cwd)``, ``begin()``, ``end() -> dict``, ``stop()``."""

    def __init__(self, *, browser: bool = True, namespace: str = "/", nice: int = 10) -> None:
        self.browser = browser
        self.nice = int(nice)  # the dashboard's --nice, and the browser's niceness
        self.namespace = namespace
        self.proc: subprocess.Popen[bytes] | None = None
        self.url = ""
        self.page_load_s = float("nan")
        self._pw: Any = None
        self._context: Any = None
        self._page: Any = None
        self._profile: tempfile.TemporaryDirectory[str] | None = None
        self._t0 = 0.0
        self._cpu0 = (0.0, 0.0)
        self._counts0 = (0, 0)

    def start(self, env: dict[str, str], cwd: Path | str) -> None:
        """Start the dashboard (and the browser on its page); returns once values are shown."""
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "drillstring_sim.cli",
                "dashboard",
                "--port",
                "0",
                "--namespace",
                self.namespace,
            ],
            env=env,
            cwd=cwd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
        )
        assert self.proc.stdout is not None
        deadline = time.monotonic() + START_TIMEOUT_S
        out = ""
        while time.monotonic() < deadline and not self.url:
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.5)
            if ready:
                line = self.proc.stdout.readline().decode(errors="replace")
                out += line
                m = re.search(r"http://127\.0\.0\.1:\d+/", line)
                if m:
                    self.url = m.group(0)
            if self.proc.poll() is not None:
                break
        if not self.url:
            raise RuntimeError(f"the dashboard did not start:\n{out[-2000:]}")
        if not self.browser:
            return
        chromium = shutil.which("chromium") or shutil.which("chromium-browser")
        if chromium is None:
            raise RuntimeError("--dashboard needs Debian's chromium (apt-get install chromium)")
        from playwright.sync_api import sync_playwright

        self._pw = sync_playwright().start()
        self._profile = tempfile.TemporaryDirectory(prefix="drillstring_chromium_")
        self._context = self._pw.chromium.launch_persistent_context(
            self._profile.name,
            executable_path=chromium,
            args=list(CHROMIUM_ARGS),
            headless=True,
            viewport={"width": 1500, "height": 1050},
        )
        self._context.set_default_timeout(120_000)  # a busy host
        self._page = self._context.new_page()
        t0 = time.monotonic()
        self._page.goto(self.url, timeout=180_000)
        while time.monotonic() < t0 + 60.0:
            if self._page.evaluate("() => !!document.querySelector('[data-signal=wob]')"):
                break
            self._page.wait_for_timeout(50)
        self.page_load_s = time.monotonic() - t0
        # the browser at the dashboard's niceness (on the node's host, run yours so: `nice`)
        root = self._browser_pid()
        for pid in _tree(root) if root is not None and self.nice else ():
            try:
                os.setpriority(os.PRIO_PROCESS, pid, self.nice)
            except OSError:
                pass

    def _browser_pid(self) -> int | None:
        """The browser's main process: the one started with this attachment's profile."""
        if self._profile is None:
            return None
        mark = self._profile.name.encode()
        for entry in Path("/proc").iterdir():
            if not entry.name.isdigit():
                continue
            try:
                cmd = (entry / "cmdline").read_bytes()
            except OSError:
                continue
            if mark in cmd and b"--type=" not in cmd:  # not a renderer / utility child
                return int(entry.name)
        return None

    def _cpu(self) -> tuple[float, float]:
        dash = tree_cpu_seconds(self.proc.pid) if self.proc is not None else 0.0
        pid = self._browser_pid() if self._pw is not None else None
        return dash, tree_cpu_seconds(pid) if pid is not None else 0.0

    def _counts(self) -> tuple[int, int]:
        if self._page is None:
            return 0, 0
        r = self._page.evaluate(
            "() => [Number(document.body.dataset.refreshes || 0),"
            " Number(document.body.dataset.chartFrames || 0)]"
        )
        return int(r[0]), int(r[1])

    def begin(self) -> None:
        """Start of the measurement window."""
        self._t0 = time.monotonic()
        self._cpu0 = self._cpu()
        self._counts0 = self._counts()

    def end(self) -> dict[str, Any]:
        """End of the window: the dashboard's figures."""
        wall = time.monotonic() - self._t0
        cpu1, counts1 = self._cpu(), self._counts()
        return {
            "dashboard_browser": self.browser,
            "dashboard_nice": self.nice,
            "dashboard_cpu_fraction": (cpu1[0] - self._cpu0[0]) / wall,
            "dashboard_browser_cpu_fraction": (cpu1[1] - self._cpu0[1]) / wall
            if self.browser
            else 0.0,
            "dashboard_page_load_s": self.page_load_s,
            "dashboard_refresh_hz": (counts1[0] - self._counts0[0]) / wall,
            "dashboard_chart_frames_hz": (counts1[1] - self._counts0[1]) / wall,
        }

    def stop(self) -> None:
        if self._context is not None:
            self._context.close()
        if self._pw is not None:
            self._pw.stop()
        if self._profile is not None:
            self._profile.cleanup()
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)

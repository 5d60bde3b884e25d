"""Serving the dashboard: a Bokeh server on 127.0.0.1, optionally with the node it watches.

Only the loopback address is bound (the page can command the simulator: it is not offered to
the network; ``docs/security.md``). Port 0 picks a free port. The page, BokehJS and its CSS
come from this server (Bokeh's own static files): no internet needed.

``drillstring-sim dashboard --with-node`` starts ``sim_node`` (its production entry point,
``python -m drillstring_sim.node.launch``, the ``sim_node`` console script) as a child with the
given ROS arguments, in this terminal, and stops it with SIGINT when the dashboard stops (or
stops itself when the node ends), so that ``make run`` gives the node and its screen in one
command and Ctrl-C finalises the bag as before.
"""

from __future__ import annotations

import os
import shlex
import signal
import socket
import subprocess
import sys
from collections.abc import Callable
from typing import Any

HOST = "127.0.0.1"
DEFAULT_PORT = 5006  # Bokeh's default
NODE_STOP_TIMEOUT_S = 30.0


def free_port(host: str = HOST) -> int:
    """A port free on ``host`` now (the OS's choice for port 0)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def check_port(port: int, host: str = HOST) -> str | None:
    """None if ``port`` can be bound on ``host`` now, else why not (port 0: always free)."""
    if port == 0:
        return None
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as exc:
            return (
                f"cannot listen on {host}:{port} ({exc.strerror}): another dashboard there? "
                "choose another --port, or --port 0 for any free one"
            )
    return None


def lower_priority(nice: int) -> None:
    """Add ``nice`` to this process's niceness (0: unchanged): a display yields the CPU to the
    simulator it watches. Threads started afterwards inherit it."""
    if nice < 0:
        raise ValueError(f"--nice must be >= 0 (a display does not outrank the node), got {nice}")
    if nice:
        os.nice(nice)


def start_node(node_args: str | list[str]) -> subprocess.Popen[bytes]:
    """``sim_node`` as a child process (inherits this terminal's output)."""
    args = shlex.split(node_args) if isinstance(node_args, str) else list(node_args)
    return subprocess.Popen([sys.executable, "-m", "drillstring_sim.node.launch", *args])


def stop_node(proc: subprocess.Popen[bytes] | None) -> int | None:
    """SIGINT the node (it finalises its bag) and wait; its exit code."""
    if proc is None:
        return None
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(NODE_STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait(5)


def serve(
    app: Callable[[Any], None],
    port: int,
    *,
    on_ready: Callable[[str], None] | None = None,
    watch: subprocess.Popen[bytes] | None = None,
) -> int:
    """Serve ``app`` (a Bokeh application function) on ``HOST:port`` until SIGINT / SIGTERM
    (or until ``watch``, a child process, ends); 0 on a clean stop."""
    import logging

    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server
    from tornado.ioloop import IOLoop, PeriodicCallback

    # a closed browser tab is not worth a warning in the node's terminal
    logging.getLogger("bokeh.server.views.ws").setLevel(logging.ERROR)
    if port == 0:
        port = free_port()
    origins = [f"{HOST}:{port}", f"localhost:{port}"]
    loop = IOLoop.current()
    server = Server(
        {"/": Application(FunctionHandler(app))},
        io_loop=loop,
        address=HOST,
        port=port,
        allow_websocket_origin=origins,
        # one unused session is dropped after a minute (a closed tab)
        unused_session_lifetime_milliseconds=60_000,
        check_unused_sessions_milliseconds=10_000,
    )
    server.start()
    url = f"http://{HOST}:{port}/"
    stopped: dict[str, int] = {}

    def stop(signum: int | None = None, _frame: Any = None) -> None:
        stopped.setdefault("code", 0)
        loop.add_callback(loop.stop)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    if watch is not None:

        def check_child() -> None:
            if watch.poll() is not None:
                print(
                    f"dashboard: the node exited with code {watch.returncode}; stopping", flush=True
                )
                stopped.setdefault("code", 0)
                loop.stop()

        PeriodicCallback(check_child, 500).start()
    if on_ready is not None:
        on_ready(url)
    try:
        loop.start()
    finally:
        server.stop()
    return stopped.get("code", 0)

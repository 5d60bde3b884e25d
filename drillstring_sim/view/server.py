"""Serving the dashboard: a Bokeh server on 127.0.0.1, optionally with the node it watches.

Only the loopback address is bound (the page can command the simulator: it is not offered to
the network; ``docs/security.md``). Port 0 picks a free port. The page, BokehJS and its CSS
come from this server (Bokeh's own static files): no internet needed. Of BokehJS the page gets
only the parts it uses (:data:`PAGE_COMPONENTS`): a Bokeh server sends every component to every
page (its tables, WebGL and MathJax bundles too, 2.3 of its 3.9 MB of script), which a browser
on a busy host spends seconds parsing before the first value shows.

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
# The BokehJS bundles the page needs: the core (plots) and the widgets (controls). Not
# bokeh-tables (no DataTable), bokeh-gl (no WebGL output), bokeh-mathjax (no TeX in a label).
PAGE_COMPONENTS = ["bokeh", "bokeh-widgets"]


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


def _page_tornado() -> type:
    """Bokeh's Tornado application, serving the page only :data:`PAGE_COMPONENTS`."""
    from bokeh.resources import Resources
    from bokeh.server.tornado import BokehTornado

    class PageTornado(BokehTornado):
        def resources(self, absolute_url: str | bool | None = None) -> Resources:
            return super().resources(absolute_url).clone(components=list(PAGE_COMPONENTS))

    return PageTornado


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
    from bokeh.server.server import BaseServer
    from bokeh.server.util import bind_sockets
    from tornado.httpserver import HTTPServer
    from tornado.ioloop import IOLoop, PeriodicCallback

    # a closed browser tab is not worth a warning in the node's terminal
    logging.getLogger("bokeh.server.views.ws").setLevel(logging.ERROR)
    # Bokeh's documented way to set up its server part by part (bokeh.server.server.BaseServer):
    # the Tornado application is ours, to send the page only the BokehJS it uses
    sockets, port = bind_sockets(HOST, port)  # port 0: the OS's choice
    origins = [f"{HOST}:{port}", f"localhost:{port}"]
    try:
        tornado_app = _page_tornado()(
            {"/": Application(FunctionHandler(app))},
            extra_websocket_origins=origins,
            absolute_url=f"http://{HOST}:{port}",
            # one unused session is dropped after a minute (a closed tab)
            unused_session_lifetime_milliseconds=60_000,
            check_unused_sessions_milliseconds=10_000,
        )
        http_server = HTTPServer(tornado_app)
        http_server.add_sockets(sockets)
    except Exception:
        for sock in sockets:
            sock.close()
        raise
    loop = IOLoop.current()
    server = BaseServer(loop, tornado_app, http_server)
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

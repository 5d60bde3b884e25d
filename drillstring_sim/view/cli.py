"""``drillstring-sim dashboard`` and ``drillstring-sim foxglove`` (the ``[view]`` extra).

This module imports neither Bokeh nor foxglove-sdk at load, so ``drillstring-sim --help`` and
every other command work without the extra; the commands say how to install it.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

INSTALL_HINT = "pip install 'drillstring_sim[view]'  (or, in a checkout: make venv)"


class ViewExtraMissing(RuntimeError):
    """A library of the ``[view]`` extra is not installed."""


def require(module: str, what: str) -> Any:
    """Import ``module`` or raise :class:`ViewExtraMissing` saying how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ViewExtraMissing(
            f"{what} needs the Python package {module.split('.')[0]!r}, which is not installed "
            f"({exc}); install the view extra: {INSTALL_HINT}"
        ) from None


def _dashboard(args: argparse.Namespace) -> int:
    try:
        require("bokeh", "drillstring-sim dashboard")
    except ViewExtraMissing as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from drillstring_sim.view import app as app_mod
    from drillstring_sim.view import server

    if not 0 <= args.port <= 65535:
        print(f"error: --port must be in [0, 65535], got {args.port}", file=sys.stderr)
        return 2
    busy = server.check_port(args.port)
    if busy is not None:
        print(f"error: {busy}", file=sys.stderr)
        return 2
    if args.nice < 0:
        print(f"error: --nice must be >= 0, got {args.nice}", file=sys.stderr)
        return 2
    if args.bag is not None:
        if args.with_node:
            print("error: --with-node and a BAG exclude each other", file=sys.stderr)
            return 2
        from drillstring_sim.bag import BagError
        from drillstring_sim.view.playback import PlaybackError, Recording

        try:
            recording = Recording.from_bag(args.bag)
        except (BagError, PlaybackError, OSError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        title = f"playback of <code>{args.bag}</code>: {recording.duration_s:.1f} s of sim time"
        application = app_mod.playback_app(recording, title)
        server.lower_priority(args.nice)
        return server.serve(application, args.port, on_ready=_announce(args, "playback"))
    from drillstring_sim.view.live import LiveClient
    from drillstring_sim.view.rigstate import RigState

    if not args.max_rate > 0:
        print(f"error: --max-rate must be > 0, got {args.max_rate}", file=sys.stderr)
        return 2
    node = server.start_node(args.node_args) if args.with_node else None
    server.lower_priority(args.nice)  # after the node's start: the node keeps its priority
    state = RigState()
    client = None
    try:
        client = LiveClient(
            state, namespace=args.namespace, node_name=args.node_name, max_rate_hz=args.max_rate
        )
        client.start()
        ns = client.namespace
        target = f"{ns.rstrip('/')}/{args.node_name}"
        title = f"live: <code>{target}</code>"
        application = app_mod.live_app(state, client, title)
        return server.serve(
            application, args.port, on_ready=_announce(args, f"attached to {target}"), watch=node
        )
    finally:
        if client is not None:
            client.close()
        rc = server.stop_node(node)
        if rc not in (None, 0):
            print(f"dashboard: the node exited with code {rc}", file=sys.stderr)


def _announce(args: argparse.Namespace, what: str) -> Any:
    def ready(url: str) -> None:
        print(f"dashboard: {url}  ({what}; 127.0.0.1 only; Ctrl-C stops)", flush=True)
        if args.browser:
            import webbrowser

            webbrowser.open(url)

    return ready


def _foxglove(args: argparse.Namespace) -> int:
    try:
        require("foxglove", "drillstring-sim foxglove")
    except ViewExtraMissing as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    from drillstring_sim.view.foxglove_bridge import run_bridge

    return run_bridge(
        namespace=args.namespace,
        port=args.port,
        max_rate_hz=args.max_rate,
        with_node=args.with_node,
        node_args=args.node_args,
    )


def register(subparsers: Any) -> None:
    """Add the ``dashboard`` and ``foxglove`` sub-commands."""
    p = subparsers.add_parser(
        "dashboard",
        help="rig-floor dashboard in the browser: the live node (or a BAG played back)",
        description=(
            "Serve the rig-floor dashboard on http://127.0.0.1:PORT/ : live figures, strip "
            "charts, the string, /diagnostics and controls of a running sim_node (or, with "
            "BAG, a recording with a time slider). Needs the [view] extra."
        ),
    )
    p.add_argument("bag", nargs="?", default=None, help="a bag folder or .mcap to play back")
    p.add_argument("--port", type=int, default=5006, help="TCP port (default 5006; 0: any free)")
    p.add_argument("--namespace", default="/", help="namespace of the node (default /)")
    p.add_argument("--node-name", default="sim_node", help="name of the node (default sim_node)")
    p.add_argument(
        "--max-rate",
        type=float,
        default=200.0,
        help="samples a second kept per topic for display (default 200)",
    )
    p.add_argument("--with-node", action="store_true", help="also start sim_node (make run does)")
    p.add_argument(
        "--node-args",
        default="",
        help='with --with-node: arguments of sim_node, e.g. "--ros-args -p record:=false"',
    )
    p.add_argument("--browser", action="store_true", help="open the page in a web browser")
    p.add_argument(
        "--nice",
        type=int,
        default=10,
        help="scheduling niceness of the dashboard (default 10: on a busy host the node's "
        "stepping thread wins the CPU; 0: normal)",
    )
    p.set_defaults(func=_dashboard)

    f = subparsers.add_parser(
        "foxglove",
        help="serve the node's topics to Foxglove (WebSocket, ros2msg schemas, CDR)",
        description=(
            "Serve a running sim_node's topics on a Foxglove WebSocket at ws://127.0.0.1:PORT "
            "(foxglove-sdk): ROS 2 schemas and the CDR bytes as received, so Foxglove decodes "
            "them as from foxglove_bridge. Open the layout config/foxglove/drillstring_sim.json "
            "in Foxglove. Needs the [view] extra."
        ),
    )
    f.add_argument("--port", type=int, default=8765, help="TCP port (default 8765; 0: any free)")
    f.add_argument("--namespace", default="/", help="namespace of the node (default /)")
    f.add_argument(
        "--max-rate",
        type=float,
        default=0.0,
        help="forward at most this many messages a second per topic (default 0: all)",
    )
    f.add_argument("--with-node", action="store_true", help="also start sim_node")
    f.add_argument("--node-args", default="", help="with --with-node: arguments of sim_node")
    f.add_argument(
        "--nice", type=int, default=10, help="scheduling niceness (default 10, as dashboard)"
    )
    f.set_defaults(func=_foxglove)

"""The package's rooms and what each may import (docs/architecture.md "Layers and modules").

Read from the source (module- and function-level imports, relative imports resolved), so that a
lazy import inside a function counts as much as one at the top: no module of the package may
import in a circle, and a room may import only the rooms below it that the architecture names.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "drillstring_sim"

# room -> the rooms it may import (besides itself). A room is a sub-package or a top-level module.
ALLOWED: dict[str, set[str]] = {
    "": set(),  # the package's own __init__
    "config": set(),
    "model": set(),
    "control": set(),
    "bag": set(),
    "measurements": {"model"},
    "provenance": set(),
    "topics": {"model", "bag", "measurements"},
    "analysis": {"bag"},
    "precompile": {"config", "model"},
    "runner": {"config", "model", "analysis", "topics", "bag"},
    "closedloop": {"config", "model", "control", "measurements"},
    "sweep": {"config", "model", "runner", "analysis", "closedloop", "control", "hil"},
    "node": {"config", "model", "control", "measurements", "topics", "bag"},
    # control: the reference laws (in-process runs) and the auto-driller replayed on a run's
    # samples (hil/autodriller_replay.py)
    "hil": {"config", "analysis", "bag", "closedloop", "control", "model", "provenance"},
    "envs": {"config", "model", "control", "closedloop", "analysis", "hil"},
    "testing": {"hil", "analysis", "config"},
    "validation": {"config", "runner", "analysis", "sweep"},
    "bench": {
        "provenance",
        "config",
        "model",
        "topics",
        "bag",
        "runner",
        "analysis",
        "sweep",
        "validation",
        "node",
        "view",  # bench --node --dashboard: the dashboard attached (view/bench_attach.py)
        "cli",
        "closedloop",
        "hil",
        "envs",
    },
    # a client of the node: its topics, the bag reader, node/input_poll's take (no node code)
    "view": {"topics", "bag", "node"},
    "cli": {"*"},
}


def _modules() -> dict[str, Path]:
    mods: dict[str, Path] = {}
    for path in PACKAGE_DIR.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = path
    return mods


def _targets(mod: str, path: Path, node: ast.AST, mods: dict[str, Path]) -> set[str]:
    """The package modules an import statement names (a `from pkg import name` names pkg.name)."""
    if isinstance(node, ast.ImportFrom):
        if node.level:
            base = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
        else:
            target = node.module or ""
        names = [f"{target}.{alias.name}" for alias in node.names] + [target]
    elif isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        return set()
    out = set()
    for name in names:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        if name.startswith("drillstring_sim.") and name != mod:
            out.add(name)
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for mod, path in mods.items():
        edges: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            edges |= _targets(mod, path, node, mods)
        graph[mod] = edges
    return graph


def _room(mod: str) -> str:
    return mod.split(".")[1] if mod.count(".") >= 1 else ""


def _cycles(graph: dict[str, set[str]], skip_faces: bool) -> list[list[str]]:
    """Strongly connected components of more than one module (iterative Tarjan)."""
    faces = {
        m for m in graph if (PACKAGE_DIR.parent / m.replace(".", "/") / "__init__.py").is_file()
    }
    edges = {m: {t for t in ts if not (skip_faces and t in faces)} for m, ts in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in edges:
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on_stack.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def test_no_import_cycle() -> None:
    """No module of the package imports in a circle (edges into a package's face skipped)."""
    assert _cycles(_graph(), skip_faces=True) == []


def test_the_cycle_finder_finds_a_cycle() -> None:
    """The check itself: a two-module circle is found."""
    assert _cycles({"a.x": {"a.y"}, "a.y": {"a.x"}, "a.z": set()}, skip_faces=False) == [
        ["a.x", "a.y"]
    ]


def test_every_room_imports_only_what_the_architecture_allows() -> None:
    wrong = []
    for mod, targets in _graph().items():
        room = _room(mod)
        assert room in ALLOWED, f"{mod}: room {room!r} is not in the architecture's table"
        allowed = ALLOWED[room]
        for target in sorted(targets):
            other = _room(target)
            if other not in (room, "") and "*" not in allowed and other not in allowed:
                wrong.append(f"{mod} imports {target} ({room} may import {sorted(allowed)})")
    assert not wrong, "\n".join(wrong)


ROS_PACKAGES = ("rclpy", "rosidl_runtime_py", "std_msgs", "sensor_msgs", "geometry_msgs")


def test_the_model_and_the_control_laws_import_no_ros() -> None:
    """The model runs offline and the control laws run anywhere: neither imports rclpy."""
    ros = []
    for path in [*(PACKAGE_DIR / "model").rglob("*.py"), *(PACKAGE_DIR / "control").rglob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            ros += [
                f"{path.name}: {n}"
                for n in names
                if n.split(".")[0] in ("rclpy", "rosidl_runtime_py")
            ]
    assert not ros, ros

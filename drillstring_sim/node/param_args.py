"""Which parameters a node was given, and by name: the refusal of unknown parameters.

Shared by ``sim_node`` (startup.py) and the controller nodes (controllers.py): a parameter given
to the node by name (``-p name:=value``, or a params-file section keyed by the node's name) that
the node does not declare is refused with one line and exit code 2; one of a wildcard section
(``/**``) is ignored with a log line, because such a file is shared by several nodes. No ROS
import (the node's private override table is read as rclpy keeps it).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

__all__ = ["addressed_parameter_names", "parameter_overrides", "unknown_parameters"]


def parameter_overrides(node: Any) -> list[str]:
    """Names given with -p or a params file (rclpy keeps them, undeclared, on the node)."""
    return list(getattr(node, "_parameter_overrides", {}))


def _ros_arg_pairs(argv: list[str]) -> list[tuple[str, str]]:
    """(flag, value) pairs of ``-p``/``--param`` and ``--params-file`` inside ``--ros-args``."""
    pairs = []
    in_ros_args = False
    for i, arg in enumerate(argv):
        if arg == "--ros-args":
            in_ros_args = True
        elif arg == "--":
            in_ros_args = False
        elif in_ros_args and arg in ("-p", "--param", "--params-file") and i + 1 < len(argv):
            pairs.append(("--params-file" if arg == "--params-file" else "-p", argv[i + 1]))
    return pairs


def _flatten(prefix: str, value: Any, names: set[str]) -> None:
    if isinstance(value, dict):
        for key, item in value.items():
            _flatten(f"{prefix}.{key}" if prefix else str(key), item, names)
    else:
        names.add(prefix)


def addressed_parameter_names(argv: list[str], node_name: str, fq_name: str) -> set[str]:
    """Parameter names given to this node by name: ``-p name:=value``, and params-file
    sections keyed by the node's name or fully qualified name (not ``/**`` or other
    wildcards, whose parameters a node that does not know them ignores)."""
    names: set[str] = set()
    keys = {node_name, fq_name, fq_name.lstrip("/")}
    for flag, value in _ros_arg_pairs(argv):
        if flag == "-p":
            names.add(value.split(":=", 1)[0])
            continue
        try:
            doc = yaml.safe_load(Path(value).read_text())
        except (OSError, yaml.YAMLError):
            continue
        if not isinstance(doc, dict):
            continue
        for key, section in doc.items():
            if "*" in str(key) or str(key) not in keys or not isinstance(section, dict):
                continue
            _flatten("", section.get("ros__parameters", {}), names)
    return names


def unknown_parameters(node: Any, argv: list[str]) -> tuple[list[str], list[str]]:
    """(named, wildcard): the given parameters ``node`` does not declare, split into those
    given to it by name (to refuse) and those of a wildcard params-file section (to ignore)."""
    unknown = sorted(n for n in parameter_overrides(node) if not node.has_parameter(n))
    if not unknown:
        return [], []
    addressed = addressed_parameter_names(argv, node.get_name(), node.get_fully_qualified_name())
    named = [n for n in unknown if n in addressed]
    return named, [n for n in unknown if n not in addressed]

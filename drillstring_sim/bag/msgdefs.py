"""ROS 2 message definitions as rosbag2 stores them: ros2msg schema text and RIHS01 hashes.

rosbag2 (Jazzy) stores, for every topic type, the type's own ``.msg`` text followed by the text of
each nested type it references, recursively (depth first, each level in alphabetical order, as
rosbag2's ``LocalMessageDefinitionSource``) and each once; every nested type is preceded by a
line of 80 ``=`` and a line ``MSG: pkg/Type``. The texts come from the ``share/<pkg>/msg`` folders
that rosidl installs next to the Python packages (in a pip venv: ``<prefix>/share``). The type
hash (REP-2011 ``RIHS01_...``) is read from the ``<Type>.json`` type description installed in the
same folder; rclpy's message classes do not expose it.
"""

from __future__ import annotations

import functools
import importlib
import json
import os
import re
import sys
from pathlib import Path
from typing import Any

SEPARATOR = "=" * 80

PRIMITIVE_TYPES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)

_TYPE_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")


class MessageTypeError(LookupError):
    """A message type name is malformed or its definition is not installed."""


def split_type_name(msg_type: str) -> tuple[str, str]:
    """``"std_msgs/msg/Float64"`` or ``"std_msgs/Float64"`` -> ``("std_msgs", "Float64")``."""
    match = _TYPE_NAME.match(msg_type.strip())
    if match is None:
        raise MessageTypeError(
            f"message type {msg_type!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'"
        )
    return match.group(1), match.group(2)


def normalize_type_name(msg_type: str) -> str:
    """The rosbag2 / ROS 2 spelling ``pkg/msg/Type``."""
    pkg, name = split_type_name(msg_type)
    return f"{pkg}/msg/{name}"


def _share_roots() -> list[Path]:
    """Candidate ``share`` folders, the ament index first (when set), then the venv prefixes."""
    roots: list[Path] = []
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            roots.append(Path(prefix) / "share")
    for prefix in (sys.prefix, sys.base_prefix):
        roots.append(Path(prefix) / "share")
    try:
        import rclpy

        # site-packages/rclpy/__init__.py -> <prefix>/share (lib/pythonX.Y/site-packages)
        roots.append(Path(rclpy.__file__).resolve().parents[4] / "share")
    except (ImportError, IndexError):
        pass
    unique: list[Path] = []
    for root in roots:
        if root not in unique and root.is_dir():
            unique.append(root)
    return unique


@functools.cache
def msg_file(msg_type: str, suffix: str = ".msg") -> Path:
    """Path of the installed ``share/<pkg>/msg/<Type><suffix>`` file of a message type."""
    pkg, name = split_type_name(msg_type)
    roots = _share_roots()
    for root in roots:
        path = root / pkg / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    searched = ", ".join(str(r) for r in roots) or "(no share folder found)"
    raise MessageTypeError(
        f"no {name}{suffix} for message type {msg_type!r} under share/{pkg}/msg in: {searched}"
    )


def _field_type_names(text: str, own_pkg: str) -> list[str]:
    """Nested (non-primitive) types referenced by the fields of a ``.msg`` text, in order."""
    deps: list[str] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        type_token = line.split()[0]
        # constants ``int8 FOO=1`` have a primitive type; arrays ``T[]``, ``T[3]``, ``T[<=3]``;
        # bounded strings ``string<=10``
        base = type_token.split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVE_TYPES:
            continue
        if "/" in base:
            pkg, name = split_type_name(base)
        elif base == "Header":
            pkg, name = "std_msgs", "Header"
        else:
            pkg, name = own_pkg, base
        dep = f"{pkg}/{name}"
        if dep not in deps:
            deps.append(dep)
    return deps


@functools.cache
def msg_text(msg_type: str) -> str:
    """The installed ``.msg`` text of one type (no nested types)."""
    return msg_file(msg_type).read_text(encoding="utf-8")


@functools.cache
def ros2msg_schema(msg_type: str) -> str:
    """Full ros2msg schema text of a type with its nested types, as rosbag2 writes it."""
    root_pkg, root_name = split_type_name(msg_type)
    root_text = msg_text(f"{root_pkg}/{root_name}")
    seen = {f"{root_pkg}/{root_name}"}
    parts = [root_text]

    def append_deps(text: str, pkg: str) -> None:
        # rosbag2 keeps each level's dependencies in a std::set: alphabetical, depth first
        for dep in sorted(_field_type_names(text, pkg)):
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = msg_text(dep)
            parts.append(f"\n{SEPARATOR}\nMSG: {dep}\n{dep_text}")
            append_deps(dep_text, split_type_name(dep)[0])

    append_deps(root_text, root_pkg)
    return "".join(parts)


@functools.cache
def type_hash(msg_type: str) -> str:
    """RIHS01 type description hash of a type, or ``""`` when its type description is absent."""
    pkg, name = split_type_name(msg_type)
    full = f"{pkg}/msg/{name}"
    try:
        path = msg_file(msg_type, ".json")
    except MessageTypeError:
        return ""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return ""
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""


@functools.cache
def get_message_class(msg_type: str) -> Any:
    """The rclpy message class of ``pkg/msg/Type`` (as ``rosidl_runtime_py`` would return)."""
    pkg, name = split_type_name(msg_type)
    try:
        module = importlib.import_module(f"{pkg}.msg")
    except ImportError as exc:
        raise MessageTypeError(
            f"message type {msg_type!r}: Python package {pkg!r} is not installed ({exc})"
        ) from exc
    try:
        return getattr(module, name)
    except AttributeError:
        raise MessageTypeError(
            f"message type {msg_type!r}: {pkg}.msg has no message {name!r}"
        ) from None

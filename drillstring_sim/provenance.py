"""Where a generated figure comes from: the commit, the date, the machine's load; and the
generated blocks of the docs (the lines between ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->``), which every table of results is written into by the command that
measured it (``bench --readme``, ``hil --write-docs``).

What the room may import: nothing of drillstring_sim.
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path
from typing import Any

__all__ = ["git_commit", "measured_where", "replace_block", "write_block"]

_HERE = Path(__file__).resolve().parent


def git_commit(*, dirty: bool = False) -> str | None:
    """The short commit of the source tree (None outside a git checkout); with ``dirty``,
    ``+dirty`` appended when tracked files differ from it (the figures are then not the
    commit's alone)."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=_HERE,
            capture_output=True,
            text=True,
            timeout=5,
        )
        if out.returncode != 0 or not out.stdout.strip():
            return None
        commit = out.stdout.strip()
        if dirty:
            status = subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no"],
                cwd=_HERE,
                capture_output=True,
                text=True,
                timeout=5,
            )
            if status.returncode == 0 and status.stdout.strip():
                commit += "+dirty"
        return commit
    except (OSError, subprocess.SubprocessError):
        return None


def measured_where() -> dict[str, Any]:
    """Date (UTC), commit (with ``+dirty``) and the load average: beside every figure."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = []
    return {
        "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "commit": git_commit(dirty=True),
        "host_cpus": os.cpu_count(),
        "load_average": load,
    }


def replace_block(text: str, name: str, block: str) -> str:
    """``text`` with the lines between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``
    replaced by ``block`` (ValueError when the markers are missing)."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if begin not in text or end not in text or text.index(begin) > text.index(end):
        raise ValueError(f"no {begin} ... {end} block to write the tables into")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{block.strip()}\n{end}{tail}"


def write_block(path: str | Path, name: str, block: str) -> None:
    """Replace the ``name`` block of the file at ``path`` by ``block`` (ValueError naming the
    file when it cannot be read or has no such block)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read it: {exc}") from None
    try:
        p.write_text(replace_block(text, name, block), encoding="utf-8")
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None

"""What the benchmarks share: where their figures were measured, and the README blocks they
write (``--readme``: the tables between a file's ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->`` markers)."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def machine() -> dict[str, Any]:
    """Where the figures were measured (for the README and the JSON)."""
    try:
        load = [round(x, 2) for x in os.getloadavg()]
    except OSError:
        load = []
    return {
        "date_utc": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "commit": _git_commit(),
        "host_cpus": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "python": platform.python_version(),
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


def write_block(path: str, name: str, block: str) -> None:
    """Replace the ``name`` block of the file at ``path`` (README.md) by ``block``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"--readme {path}: cannot read it: {exc}") from None
    try:
        p.write_text(replace_block(text, name, block), encoding="utf-8")
    except ValueError as exc:
        raise ValueError(f"--readme {path}: {exc}") from None

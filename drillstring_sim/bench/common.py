"""What the benchmarks share: where their figures were measured, and the README blocks they
write (``--readme``: the tables between a file's ``<!-- NAME:begin -->`` and
``<!-- NAME:end -->`` markers)."""

from __future__ import annotations

import os
import platform
import time
from typing import Any

from drillstring_sim import provenance
from drillstring_sim.provenance import git_commit, replace_block

__all__ = ["machine", "replace_block", "write_block"]


def _git_commit() -> str | None:
    return git_commit()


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


def write_block(path: str, name: str, block: str) -> None:
    """Replace the ``name`` block of the file at ``path`` (README.md) by ``block``
    (provenance.write_block; its ValueError names the option ``--readme``)."""
    try:
        provenance.write_block(path, name, block)
    except ValueError as exc:
        raise ValueError(f"--readme {exc}") from None

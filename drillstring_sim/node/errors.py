"""Why ``sim_node`` cannot start or cannot go on, and how such an error is written in one line.

The exit codes of the program follow from these (see :func:`.startup.main`):

- :class:`StartupError` (like :class:`~drillstring_sim.node.params.ParamError`): bad
  parameters, config or bag folder: exit code 2;
- :class:`SolverFailure`: the model diverged; with ``on_solver_error`` exit (or a model that
  cannot be built at all) exit code 1, with pause the node reports it and goes on;
- a recording stopped on an error (:mod:`.recorder`, ``EXIT_RECORD_ERROR``): exit code 3.

No ROS and nothing else of the package is imported here, so that every part of the node (the
lifecycle transitions, start-up, the stepping loop) can name these errors;
:func:`non_finite_fields` is the stepping loop's guard that makes a period with NaN or Inf
outputs a :class:`SolverFailure`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

__all__ = ["SolverFailure", "StartupError", "non_finite_fields", "one_line"]


class StartupError(RuntimeError):
    """The node cannot start: bad parameters, config or bag folder (exit code 2)."""


class SolverFailure(RuntimeError):
    """The model diverged (SolverError or non-finite outputs); the message says what and when,
    in physical words first where the model gave them (SolverError.physical), and ``advice``
    what the user can do (SolverError.advice: restore, reset, which input to change)."""

    def __init__(self, message: str, advice: str = "") -> None:
        super().__init__(message)
        self.advice = advice


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (its type's name when it has none)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def non_finite_fields(out: Any) -> list[str]:
    """Names of StepOutputs fields holding NaN or Inf (scalars and arrays).

    Every period, so a fast path first: the sum of the float fields, and of each float array,
    is finite when each of them is (NaN and Inf propagate through a sum); only when a sum is
    not (or a field's type is not the one seen first) are the fields looked at one by one."""
    kinds = _FIELD_KINDS.get(type(out))
    if kinds is None:
        kinds = _FIELD_KINDS[type(out)] = _field_kinds(out)
    floats, arrays = kinds
    try:
        total = 0.0
        for name in floats:
            total += getattr(out, name)
        for name in arrays:
            total += float(getattr(out, name).sum())
        if math.isfinite(total):
            return []
    except (TypeError, AttributeError):
        pass
    bad = []
    for f in dataclasses.fields(out):
        value = getattr(out, f.name)
        if isinstance(value, (bool, int, np.bool_, np.integer)) or value is None:
            continue
        if isinstance(value, float):
            if not math.isfinite(value):
                bad.append(f.name)
        elif isinstance(value, np.ndarray) and value.dtype.kind == "f":
            if not np.all(np.isfinite(value)):
                bad.append(f.name)
    return bad


_FIELD_KINDS: dict[type, tuple[tuple[str, ...], tuple[str, ...]]] = {}


def _field_kinds(out: Any) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(float fields, float-array fields) of a StepOutputs, as :func:`non_finite_fields` checks
    them (bools and integers cannot be non-finite)."""
    floats, arrays = [], []
    for f in dataclasses.fields(out):
        value = getattr(out, f.name)
        if isinstance(value, float):
            floats.append(f.name)
        elif isinstance(value, np.ndarray) and value.dtype.kind == "f":
            arrays.append(f.name)
    return tuple(floats), tuple(arrays)

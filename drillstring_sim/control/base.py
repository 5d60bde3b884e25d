"""The interface every control law implements (ros2_control style: read, update, write).

A control law is a plain object with ``update(t_s, measurements) -> commands``: ``t_s`` is
the sample time on the simulation's one time base (the header stamp of the sample), the
measurements and commands are dictionaries of floats keyed by the names of
``MEASUREMENTS``/``COMMANDS``. It imports neither ROS nor the model, so the same object runs
in a unit test, in a ROS node and in a scenario runner.

Samples must come in increasing time. A sample whose time does not increase, or whose
measurements are missing or not finite, is rejected: the previous command is returned
unchanged and ``rejected`` counts it, so a controller under a bad sensor holds its output
instead of raising inside a control loop.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

__all__ = ["SampledController"]


class SampledController:
    """Common sampling logic: sample interval, input checks, hold on bad samples."""

    #: names of the measurements ``update`` reads
    MEASUREMENTS: tuple[str, ...] = ()
    #: names of the commands ``update`` returns
    COMMANDS: tuple[str, ...] = ()
    #: an interval longer than this (s) is treated as a restart of the sampling
    max_interval_s: float = 1.0

    def __init__(self) -> None:
        self.t_last_s: float | None = None
        self.rejected = 0
        self.last_reject_reason = ""
        self._command: dict[str, float] | None = None

    def reset(self) -> None:
        """Forget all state: the next sample starts the law afresh."""
        self.t_last_s = None
        self._command = None
        self._reset_law()

    def initial_command(self) -> dict[str, float]:
        """The command to apply before the first sample (the law's neutral output)."""
        return self._initial_command()

    def update(self, t_s: float, measurements: Mapping[str, float]) -> dict[str, float]:
        """One sample: check it, run the law over the interval since the last one."""
        reason = self._check(t_s, measurements)
        if reason:
            self.rejected += 1
            self.last_reject_reason = reason
            if self._command is None:
                return self._initial_command()
            return dict(self._command)
        if self.t_last_s is None or t_s - self.t_last_s > self.max_interval_s:
            dt_s = None
        else:
            dt_s = t_s - self.t_last_s
        self.t_last_s = float(t_s)
        self._command = self._law(dt_s, {k: float(measurements[k]) for k in self.MEASUREMENTS})
        return dict(self._command)

    def _check(self, t_s: float, measurements: Mapping[str, float]) -> str:
        if not isinstance(t_s, (int, float)) or not math.isfinite(t_s):
            return f"sample time {t_s!r} is not a finite number"
        if self.t_last_s is not None and t_s <= self.t_last_s:
            return f"sample time {t_s!r} s does not increase (last {self.t_last_s!r} s)"
        for name in self.MEASUREMENTS:
            value = measurements.get(name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                return f"measurement {name!r} = {value!r} is missing or not finite"
        return ""

    # for the subclasses -----------------------------------------------------------------------

    def _reset_law(self) -> None:
        raise NotImplementedError

    def _initial_command(self) -> dict[str, float]:
        raise NotImplementedError

    def _law(self, dt_s: float | None, m: dict[str, float]) -> dict[str, float]:
        """The control law; ``dt_s`` is None on the first sample (initialise the states)."""
        raise NotImplementedError

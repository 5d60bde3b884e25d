"""Progress of a HIL run on the terminal, as ``drillstring-sim run`` shows its own.

A run's ``sim_node`` is a process of its own that writes its log to ``DIR/RUN/sim_node.log``;
its status line (node/diagnostics.py: once when stepping starts, then every
``status_period_s``) names the model time and the real-time factor of the last window:
``model time 12.34 s | lockstep | RTF 1.23 | WOB ...``. :class:`RunProgress` reads the new part
of that log whenever it is polled and shows the model time against the scenario's duration:
a tqdm bar on stderr when stderr is a terminal (like ``run``'s), else one plain line every
:data:`PLAIN_PERIOD_S` of wall time (a CI log), so the controlled run is no longer a long
silence.
"""

from __future__ import annotations

import re
import sys
import time
from pathlib import Path
from typing import IO, Any

__all__ = ["STATUS_RE", "RunProgress", "parse_status"]

# The node's status line (node/diagnostics.py, NodeHealth.status_line): model time, clock mode
# (with " (paused)"), and on the periodic lines the real-time factor of the window.
STATUS_RE = re.compile(
    r"model time (?P<t>\d+(?:\.\d+)?) s \| (?P<mode>[a-z_]+)(?: \(paused\))? \|"
    r"(?: RTF (?P<rtf>\d+(?:\.\d+)?) \|)?"
)
PLAIN_PERIOD_S = 10.0


def parse_status(text: str) -> tuple[float, float | None] | None:
    """(model time s, real-time factor or None) of the last status line in ``text``."""
    matches = list(STATUS_RE.finditer(text))
    if not matches:
        return None
    last = matches[-1]
    rtf = last.group("rtf")
    return float(last.group("t")), None if rtf is None else float(rtf)


class RunProgress:
    """The model time of one run against ``duration_s``, read from ``log_path`` (see the module
    docstring). ``poll()`` often, ``close()`` at the end (prints the last state)."""

    def __init__(
        self, label: str, duration_s: float, log_path: Path, stream: IO[str] | None = None
    ) -> None:
        self.label = label
        self.duration_s = float(duration_s)
        self.log_path = Path(log_path)
        self.stream = sys.stderr if stream is None else stream
        self.model_t_s = 0.0
        self.rtf: float | None = None
        self._offset = 0
        self._tail = ""  # an incomplete last line
        self._t0 = time.monotonic()
        self._printed = -float("inf")
        self._bar: Any = None
        isatty = getattr(self.stream, "isatty", None)
        if isatty is not None and isatty():
            from tqdm import tqdm

            self._bar = tqdm(
                total=round(self.duration_s, 6),
                desc=label,
                unit="s",
                file=self.stream,
                leave=False,
                bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s model time "
                "[{elapsed}<{remaining}{postfix}]",
            )

    def _read(self) -> str:
        try:
            with self.log_path.open("rb") as f:
                f.seek(self._offset)
                data = f.read()
        except OSError:  # not written yet
            return ""
        self._offset += len(data)
        text = self._tail + data.decode(errors="replace")
        complete, _, self._tail = text.rpartition("\n")
        return complete

    def poll(self, *, final: bool = False) -> None:
        """Read what the node logged since the last poll and show the newest model time
        (``final``: the plain line in any case, the last state)."""
        found = parse_status(self._read())
        if found is None and not final:
            return
        if found is not None:
            self.model_t_s, rtf = found
            self.rtf = rtf if rtf is not None else self.rtf
        if self._bar is not None:
            self._bar.n = round(min(self.model_t_s, self.duration_s), 6)
            if self.rtf is not None:
                self._bar.set_postfix_str(f"RTF {self.rtf:.2f}", refresh=False)
            self._bar.refresh()
            return
        now = time.monotonic()
        if final or now - self._printed >= PLAIN_PERIOD_S:
            self._printed = now
            print(self.line(), file=self.stream, flush=True)

    def line(self) -> str:
        """The progress as one plain line."""
        rtf = "" if self.rtf is None else f", RTF {self.rtf:.2f}"
        return (
            f"{self.label}: model time {self.model_t_s:.1f} of {self.duration_s:g} s"
            f"{rtf} ({time.monotonic() - self._t0:.0f} s wall)"
        )

    def close(self, completed: bool = False) -> None:
        """The end of the run: ``completed`` (the node ended its run: the model time is the
        whole duration; the runner says so itself) or not (the last state it reached, printed
        once more); the bar removed."""
        if completed:
            self.model_t_s = max(self.model_t_s, self.duration_s)
            if self._bar is not None:
                self._bar.n = round(self.duration_s, 6)
                self._bar.refresh()
        else:
            self.poll(final=True)
        if self._bar is not None:
            self._bar.close()

"""Did a run keep real time? sim_node's own pacing status, read back from the bag.

Every ``diagnostics`` message of sim_node holds a ``drillstring_sim: pacing`` status over its
window (node/diagnostics.py): the real-time factor, how far the stepping fell behind the wall
clock, the periods that took longer than one period (overruns) and the load (step time over
period). :func:`pacing_kpis` gathers them over a run: for a ``--real-time`` run (the drill_stand
scenario) that is the answer to "keeps real time"; in lockstep the real-time factor only says
how fast the loop ran.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

__all__ = ["pacing_kpis"]

PACING_STATUS = "drillstring_sim: pacing"


def _values(status: Any) -> dict[str, float]:
    out: dict[str, float] = {}
    for kv in status.values:
        try:
            out[kv.key] = float(kv.value)
        except ValueError:
            out[kv.key] = (
                math.nan if kv.value not in ("true", "false") else float(kv.value == "true")
            )
    return out


DIAGNOSTICS_TOPIC = "diagnostics"


def pacing_kpis(bag: Path | str) -> dict[str, Any]:
    """The pacing of a run from the ``diagnostics`` of its bag (NaN where there are none)."""
    from drillstring_sim.bag import read_bag
    from drillstring_sim.bag.reader import topic_names

    names = [n for n in topic_names(Path(bag)) if n.strip("/").endswith(DIAGNOSTICS_TOPIC)]
    topics = read_bag(Path(bag), topics=names) if names else {}
    return pacing_from_series(min(topics.items(), default=(None, None))[1])


def pacing_from_series(series: Any) -> dict[str, Any]:
    """:func:`pacing_kpis` of the ``diagnostics`` series already read (None: none)."""
    windows = []
    if series is not None:
        for msg in series.messages:
            for status in msg.status:
                if status.name == PACING_STATUS:
                    windows.append(_values(status))
    nan = math.nan
    if not windows:
        return {"pacing_windows": 0}
    # the first window covers the start-up (the model's first period, the controllers joining)
    steady = windows[1:] or windows
    rtf = [w.get("real_time_factor", nan) for w in steady]
    return {
        "pacing_windows": len(windows),
        "real_time": bool(windows[-1].get("real_time", 0.0)),
        "rtf_min": min(rtf),
        "rtf_mean": sum(rtf) / len(rtf),
        "lag_max_s": max(w.get("lag_max_s", nan) for w in windows),
        "behind_periods_max": max(w.get("behind_periods_max", nan) for w in windows),
        "overruns_total": int(windows[-1].get("overruns_total", 0.0)),
        "load_max": max(w.get("load", nan) for w in steady),
        "load_mean": sum(w.get("load", nan) for w in steady) / len(steady),
        "step_time_max_ms": max(w.get("step_time_max_ms", nan) for w in windows),
    }

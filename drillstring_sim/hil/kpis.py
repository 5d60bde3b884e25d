"""The KPIs of one HIL run, from its bag, through :mod:`drillstring_sim.analysis`.

``compute_metrics`` (analysis/metrics.py) gives the stick-slip, event, spectral and range
metrics; this module only picks them out under the names of ``kpis.json`` and adds the two
plain statistics it does not hold (WOB standard deviation, surface-torque maximum, both over
the same analysis window):

================================  ==========================================================
``stick_fraction``                 stick samples / all samples (``|bit speed| < 0.1 rad/s``)
``stick_slip_severity``            ``(max - min) / (2 mean)`` of the bit speed
``bit_speed_max_over_rotary``      bit speed maximum over the nominal rotary speed
``wob_std_n``                      standard deviation of the WOB
``wob_heave_amplitude_n``          WOB amplitude at the heave frequency (refined peak)
``bounce_events``                  entries into WOB = 0
``top_tension_range_n``            hook-load max - min
``stroke_range_m``                 compensator stroke max - min
``surface_torque_max_nm``          surface torque maximum
``wob_tracking_rms_n``             RMS of WOB - set-point while drilling (auto-driller)
``wob_overshoot_n``                the worst WOB step's overshoot (per step: ``wob_steps``)
``wob_settling_s``                 the worst WOB step's settling time to +/-5 %
``rop_mean_m_s``                   mean rate of penetration
``depth_drilled_m``                hole depth at the end minus at the start
``mse_mean_pa``                    Teale's mechanical specific energy, mean while cutting
``block_travel_m``                 block height at the start minus at the end (lowered)
``duration_s``                     analysed duration
================================  ==========================================================

The drilling KPIs (:mod:`.drilling`) are NaN for a run that does not drill, the WOB set-point
ones for a scenario without the auto-driller; ``pacing`` (:mod:`.pacing`) says whether a
``--real-time`` run kept real time.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from drillstring_sim import config as config_mod
from drillstring_sim.analysis.loader import load_record
from drillstring_sim.analysis.metrics import compute_metrics

__all__ = ["KPI_KEYS", "kpis_from_bag", "kpis_from_record"]

KPI_KEYS: tuple[str, ...] = (
    "stick_fraction",
    "stick_slip_severity",
    "bit_speed_max_over_rotary",
    "wob_std_n",
    "wob_heave_amplitude_n",
    "bounce_events",
    "top_tension_range_n",
    "stroke_range_m",
    "surface_torque_max_nm",
    "wob_tracking_rms_n",
    "wob_overshoot_n",
    "wob_settling_s",
    "rop_mean_m_s",
    "depth_drilled_m",
    "mse_mean_pa",
    "block_travel_m",
    "duration_s",
    "wall_s",
)


def kpis_from_record(
    record: Any, t_start_s: float, heave_period_s: float | None, stroke_limits_m: Any = None
) -> dict[str, Any]:
    """KPIs of a Record over ``[t_start_s, end]`` (``wall_s`` is added by the runner)."""
    m = compute_metrics(record, heave_period_s=heave_period_s, t_start_s=t_start_s)
    win = record.window(t_start_s, None)
    heave = m["spectra"]["wob"]["components"].get("heave")
    stroke = m["stroke"]
    limits = None if stroke_limits_m is None else [float(x) for x in stroke_limits_m]
    return {
        "stick_fraction": m["stick_slip"]["stick_fraction"],
        "stick_slip_severity": m["stick_slip"]["severity"],
        "bit_speed_max_over_rotary": m["bit_speed"]["max_over_rotary"],
        "wob_std_n": float(np.std(win.wob_n)),
        "wob_heave_amplitude_n": float("nan") if heave is None else heave["true_amp"],
        "bounce_events": m["events"]["bounce_entries"],
        "top_tension_range_n": float(np.ptp(win.top_tension_n)),
        "stroke_range_m": stroke["range"],
        "surface_torque_max_nm": float(np.max(win.top_torque_nm)),
        "duration_s": m["record"]["duration_s"],
        # context for the reader
        "bit_speed_min_rad_s": m["bit_speed"]["min"],
        "bit_speed_max_rad_s": m["bit_speed"]["max"],
        "bit_speed_mean_rad_s": m["bit_speed"]["mean"],
        "rotary_speed_rad_s": m["record"]["rotary_speed_rad_s"],
        "wob_mean_n": m["wob"]["mean"],
        "stroke_min_m": stroke["min"],
        "stroke_max_m": stroke["max"],
        "stroke_limits_m": limits,
        "stroke_within_limits": None
        if limits is None
        else bool(limits[0] < stroke["min"] and stroke["max"] < limits[1]),
        "heave_period_s": heave_period_s,
        "analysis_start_s": float(t_start_s),
        "compensator_force_cmd_range_n": [
            float(np.min(win.compensator_force_cmd_n)),
            float(np.max(win.compensator_force_cmd_n)),
        ],
    }


def scenario_config(scenario: Any) -> Any:
    """The scenario's resolved configuration (what sim_node runs and publishes)."""
    return config_mod.load_config(
        None if scenario.case is None else str(scenario.case), list(scenario.overrides)
    )


def kpis_from_bag(
    bag: Path,
    scenario: Any,
    replay: Any | None = None,
    steps_from: Any | None = None,
    record: Any | None = None,
    pacing: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """KPIs of a run's bag for a :class:`~.scenario.Scenario`: the standard ones, the drilling
    ones (``replay``: the auto-driller replayed on this run; ``steps_from``: the replay whose
    set-points judge it, default ``replay``) and the pacing."""
    from drillstring_sim.hil.drilling import drilling_kpis
    from drillstring_sim.hil.pacing import pacing_kpis

    cfg = scenario_config(scenario)
    heave = cfg.platform.heave
    period = heave.period_s if heave.amplitude_m > 0 and heave.period_s > 0 else None
    comp = cfg.compensator
    limits = comp.stroke_limits_m if comp.enabled else None
    record = load_record(bag) if record is None else record
    kpis = kpis_from_record(record, scenario.analysis_start_s, period, limits)
    kpis.update(drilling_kpis(record, replay, scenario.analysis_start_s, steps_from))
    kpis["pacing"] = pacing_kpis(bag) if pacing is None else pacing
    return kpis

"""The KPIs of one HIL run, from its bag, and what a comparison of two runs says.

``compute_metrics`` (analysis/metrics.py) gives the spectral, event and range metrics; this
module picks them out under the names of ``kpis.json`` and adds what a controller benchmark
needs besides: every ratio normalised by the run's **set-point** (the speed its top drive is
asked to hold: the case's ``top_drive.rotary_speed_rad_s``, the same for the baseline and the
controlled run, so a controller that runs faster is not rewarded for it), the mean top-drive and
bit speeds, whether the loop stayed stable and whether a command went past the plant's limits.
:data:`KPI_DOCS` documents every key (docs/controllers.md prints it).

The drilling KPIs (:mod:`.drilling`) are NaN for a run that does not drill, the WOB set-point
ones for a scenario without the auto-driller; ``pacing`` (:mod:`.pacing`) says whether a
``--real-time`` run kept real time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from drillstring_sim.analysis.loader import load_record
from drillstring_sim.analysis.metrics import DEFAULT_STICK_THRESHOLD_RAD_S, compute_metrics
from drillstring_sim.hil.scenario import TARGETS

__all__ = [
    "GROWTH_MAX",
    "KPI_DOCS",
    "KPI_KEYS",
    "SATURATED_MAX",
    "SPEED_MATCH_TOLERANCE",
    "compare",
    "config_kpis",
    "evaluate_targets",
    "kpis_from_bag",
    "kpis_from_config",
    "kpis_from_record",
    "run_config",
]

#: mean top-drive speeds of two runs further apart than this (relative) are not a fair
#: comparison: the runner adds a baseline at the controlled run's mean speed
SPEED_MATCH_TOLERANCE = 0.02
#: a loop whose oscillation grows more than this over the analysis window is unstable
GROWTH_MAX = 2.0
#: a loop whose actuator sits at its limit in more than this share of the window is unstable
SATURATED_MAX = 0.01

KPI_DOCS: dict[str, str] = {
    "stick_fraction": (
        f"share of the window's samples with |bit speed| < {DEFAULT_STICK_THRESHOLD_RAD_S:g} rad/s"
    ),
    "stick_slip_severity": (
        "(max - min) / (2 set-point) of the bit speed: the bit-speed swing over the run's "
        "set-point (0: steady; about 1: full stick-slip)"
    ),
    "bit_speed_max_over_setpoint": "bit speed maximum / the run's set-point",
    "top_drive_speed_mean_rad_s": "mean measured top-drive speed (rad/s)",
    "bit_speed_mean_rad_s": "mean bit speed (rad/s)",
    "speed_tracking": "(mean top-drive speed - set-point) / set-point",
    "wob_std_n": "standard deviation of the WOB (N)",
    "wob_heave_amplitude_n": "WOB amplitude at the heave frequency, refined peak (N)",
    "bounce_events": "entries into WOB = 0 (bit off bottom)",
    "top_tension_range_n": "hook load max - min (N)",
    "stroke_range_m": "compensator stroke max - min (m)",
    "active_force_range_n": "applied active compensator force max - min (N)",
    "surface_torque_max_nm": "surface torque maximum (N m)",
    "oscillation_growth": (
        "RMS about its trend line of the WOB and of the bit speed over the last third of the "
        "window over that of the first third, the larger of the two (> 1: growing)"
    ),
    "actuator_saturated_fraction": (
        "share of the window with an applied command at the plant's limit (active force at "
        "its range, rotary speed at 0 or its range)"
    ),
    "commands_past_limits": (
        "periods whose raw command asked more than the plant allows (a step above the slew "
        "limit in one period, a value beyond the range); 0: the controller knows its actuator"
    ),
    "stable": (
        f"completed, oscillation_growth <= {GROWTH_MAX:g} and actuator_saturated_fraction <= "
        f"{SATURATED_MAX:g}"
    ),
    "wob_tracking_rms_n": "RMS of WOB - the auto-driller's set-point while drilling (N)",
    "wob_overshoot_n": "the worst WOB step's overshoot (N; per step: ``wob_steps``)",
    "wob_settling_s": (
        "the worst WOB step's settling time to +/-5 % (s; inf: a step still outside the band "
        "at its end)"
    ),
    "wob_overshoot_pct": "the worst WOB step's overshoot, % of its set-point",
    "wob_step_mean_error_pct": (
        "the worst WOB step's |mean WOB over its second half - set-point|, % of the set-point"
    ),
    "wob_mean_error_pct": (
        "mean WOB - set-point while drilling in the analysis window, % of the mean set-point"
    ),
    "rop_mean_m_s": "mean rate of penetration (m/s)",
    "depth_drilled_m": "hole depth at the end minus at the start (m)",
    "mse_mean_pa": "Teale's mechanical specific energy, mean while cutting (Pa)",
    "block_travel_m": "block height at the start minus at the end (m, lowered)",
    "block_travel_total_m": "the same over the whole run, not only the analysis window (m)",
    "drilloff_strength_error_pct": (
        "drill-off test: (S recovered from the surface signals - S configured) / S configured (%)"
    ),
    "duration_s": "analysed duration (s)",
    "wall_s": "wall time of the whole run, process start to exit (s)",
}
#: the rows of the KPI tables
KPI_KEYS: tuple[str, ...] = (
    "stick_fraction",
    "stick_slip_severity",
    "bit_speed_max_over_setpoint",
    "top_drive_speed_mean_rad_s",
    "bit_speed_mean_rad_s",
    "wob_std_n",
    "wob_heave_amplitude_n",
    "bounce_events",
    "top_tension_range_n",
    "stroke_range_m",
    "active_force_range_n",
    "surface_torque_max_nm",
    "wob_tracking_rms_n",
    "wob_overshoot_n",
    "wob_settling_s",
    "wob_overshoot_pct",
    "wob_step_mean_error_pct",
    "wob_mean_error_pct",
    "rop_mean_m_s",
    "depth_drilled_m",
    "mse_mean_pa",
    "block_travel_m",
    "block_travel_total_m",
    "drilloff_strength_error_pct",
    "duration_s",
    "wall_s",
)


def _rms_detrended(x: np.ndarray) -> float:
    """RMS about the least-squares line of ``x`` (a slow drift of the operating point is not
    an oscillation)."""
    if x.size < 2:
        return math.nan
    k = np.arange(x.size, dtype=float)
    slope, offset = np.polyfit(k, x, 1)
    return float(np.sqrt(np.mean((x - (slope * k + offset)) ** 2)))


def _growth(x: np.ndarray) -> float:
    """Detrended RMS of the last third over that of the first third (floored at a thousandth
    of the signal's scale, so a steady signal gives about 1, not 0/0)."""
    n = x.size // 3
    if n < 2 or not np.all(np.isfinite(x)):
        return math.nan
    floor = 1e-3 * max(float(np.max(np.abs(x))), 1e-12)
    return (_rms_detrended(x[-n:]) + floor) / (_rms_detrended(x[:n]) + floor)


def _past_limits(
    raw: np.ndarray | None, start: float, rate_max: float, range_max: float, period_s: float
) -> int:
    """Periods whose raw command stepped by more than ``rate_max * period`` from the previous
    command (the first from ``start``, the plant's initial value) or lay beyond ``range_max``."""
    if raw is None:
        return 0
    given = raw[np.isfinite(raw)]
    if given.size == 0:
        return 0
    steps = np.abs(np.diff(np.concatenate(([start], given))))
    slack = 1e-9 * max(1.0, float(np.max(np.abs(given))))
    over_rate = int(np.count_nonzero(steps > rate_max * period_s + slack))
    return over_rate + int(np.count_nonzero(np.abs(given) > range_max + slack))


def kpis_from_record(
    record: Any,
    t_start_s: float,
    heave_period_s: float | None,
    setpoint_rad_s: float,
    stroke_limits_m: Any = None,
    config: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """KPIs of a Record over ``[t_start_s, end]`` (``wall_s`` is added by the runner).

    ``config``: the run's resolved configuration mapping (``/sim/config``), for the plant's
    actuator limits and its initial state (the saturation and limit checks; None: skipped).
    """
    if not (math.isfinite(setpoint_rad_s) and setpoint_rad_s > 0.0):
        raise ValueError(f"set-point {setpoint_rad_s!r} rad/s must be > 0")
    m = compute_metrics(record, heave_period_s=heave_period_s, t_start_s=t_start_s)
    win = record.window(t_start_s, None)
    heave = m["spectra"]["wob"]["components"].get("heave")
    stroke = m["stroke"]
    limits = None if stroke_limits_m is None else [float(x) for x in stroke_limits_m]
    bit = win.bit_speed_rad_s
    top = win.top_drive_speed_rad_s
    if top is None or not np.all(np.isfinite(top)):  # a record without the measured speed
        top = win.rotary_speed_cmd_rad_s
    force = win.compensator_force_cmd_n
    saturated, past = math.nan, 0
    if config is not None:
        ip = config["inputs"]
        period = float(config["numerics"]["output_period_s"])
        at_limit = np.abs(force) >= (1.0 - 1e-3) * float(ip["compensator_force_limit_n"])
        rot = win.rotary_speed_cmd_rad_s
        rot_max = float(ip["rotary_speed_limit_rad_s"])
        at_limit |= (rot <= 0.0) | (rot >= (1.0 - 1e-3) * rot_max)
        saturated = float(np.mean(at_limit))
        rotary0 = (
            float(config["top_drive"]["rotary_speed_rad_s"])
            if config["numerics"]["initial_state"] == "steady_rotation"
            else 0.0
        )
        past = _past_limits(
            record.rotary_speed_cmd_raw_rad_s,
            rotary0,
            float(ip["rotary_acceleration_limit_rad_s2"]),
            rot_max,
            period,
        ) + _past_limits(
            record.compensator_force_cmd_raw_n,
            0.0,
            float(ip["compensator_force_rate_limit_n_s"]),
            float(ip["compensator_force_limit_n"]),
            period,
        )
    growth = max(_growth(win.wob_n), _growth(bit))
    top_mean = float(np.mean(top))
    kpis: dict[str, Any] = {
        "stick_fraction": m["stick_slip"]["stick_fraction"],
        "stick_slip_severity": float((np.max(bit) - np.min(bit)) / (2.0 * setpoint_rad_s)),
        "bit_speed_max_over_setpoint": float(np.max(bit) / setpoint_rad_s),
        "top_drive_speed_mean_rad_s": top_mean,
        "bit_speed_mean_rad_s": float(np.mean(bit)),
        "speed_tracking": (top_mean - setpoint_rad_s) / setpoint_rad_s,
        "wob_std_n": float(np.std(win.wob_n)),
        "wob_heave_amplitude_n": float("nan") if heave is None else heave["true_amp"],
        "bounce_events": m["events"]["bounce_entries"],
        "top_tension_range_n": float(np.ptp(win.top_tension_n)),
        "stroke_range_m": stroke["range"],
        "active_force_range_n": float(np.ptp(force)),
        "surface_torque_max_nm": float(np.max(win.top_torque_nm)),
        "oscillation_growth": growth,
        "actuator_saturated_fraction": saturated,
        "commands_past_limits": past,
        "stable": bool(
            math.isfinite(growth)
            and growth <= GROWTH_MAX
            and not (saturated > SATURATED_MAX)  # NaN (no config): not judged
        ),
        "duration_s": m["record"]["duration_s"],
        # context for the reader
        "setpoint_rad_s": float(setpoint_rad_s),
        "bit_speed_min_rad_s": m["bit_speed"]["min"],
        "bit_speed_max_rad_s": m["bit_speed"]["max"],
        "wob_mean_n": m["wob"]["mean"],
        "stroke_min_m": stroke["min"],
        "stroke_max_m": stroke["max"],
        "stroke_limits_m": limits,
        "stroke_within_limits": None
        if limits is None
        else bool(limits[0] < stroke["min"] and stroke["max"] < limits[1]),
        "heave_period_s": heave_period_s,
        "analysis_start_s": float(t_start_s),
        "compensator_force_cmd_range_n": [float(np.min(force)), float(np.max(force))],
    }
    return kpis


def run_config(bag: Path) -> dict[str, Any]:
    """The resolved configuration a run's bag recorded (``/sim/config``'s ``config``)."""
    from drillstring_sim.bag import read_bag

    series = read_bag(bag, ["/sim/config"])
    config = series.get("/sim/config")
    if config is None or not config.messages:
        raise ValueError(f"{bag}: no /sim/config recorded")
    return yaml.safe_load(config.messages[0].data)["config"]


def kpis_from_config(
    record: Any,
    config: Mapping[str, Any],
    t_start_s: float,
    *,
    replay: Any | None = None,
    steps_from: Any | None = None,
) -> dict[str, Any]:
    """KPIs of a Record over ``[t_start_s, end]`` of a run on the resolved configuration
    mapping ``config`` (what ``/sim/config`` carries, ``config.to_dict(cfg)``): the set-point,
    the heave period, the stroke limits and the plant's limits from it; the drilling ones
    (``replay``: the auto-driller replayed on this run; ``steps_from``: the replay whose
    set-points judge it, default ``replay``). The one definition of the KPIs for a bag
    (:func:`kpis_from_bag`) and an in-process run (:func:`config_kpis`)."""
    from drillstring_sim.hil.drilling import drilling_kpis

    heave = config["platform"]["heave"]
    period = (
        float(heave["period_s"]) if heave["amplitude_m"] > 0 and heave["period_s"] > 0 else None
    )
    comp = config["compensator"]
    limits = comp.get("stroke_limits_m") if comp["enabled"] else None
    setpoint = float(config["top_drive"]["rotary_speed_rad_s"])
    kpis = kpis_from_record(record, t_start_s, period, setpoint, limits, config)
    kpis.update(drilling_kpis(record, replay, t_start_s, steps_from))
    kpis["sensors"] = dict(config.get("sensors") or {})  # the MRU's sensor model of the run
    return kpis


def kpis_from_bag(
    bag: Path,
    t_start_s: float,
    *,
    replay: Any | None = None,
    steps_from: Any | None = None,
    record: Any | None = None,
    pacing: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """KPIs of a run's bag over ``[t_start_s, end]``, with the configuration the bag recorded
    (:func:`kpis_from_config`), and sim_node's pacing from its diagnostics (``record``,
    ``pacing``: already read from the bag, else read here)."""
    from drillstring_sim.hil.pacing import pacing_kpis

    record = load_record(bag) if record is None else record
    kpis = kpis_from_config(
        record, run_config(bag), t_start_s, replay=replay, steps_from=steps_from
    )
    kpis["pacing"] = pacing_kpis(bag) if pacing is None else pacing
    return kpis


def config_kpis(record: Any, cfg: Any, t_start_s: float) -> dict[str, Any]:
    """KPIs of a Record of an in-process run on the configuration ``cfg`` (a SimConfig) over
    ``[t_start_s, end]``: :func:`kpis_from_config` of ``config.to_dict(cfg)``, the mapping
    sim_node records on ``/sim/config``, so that both loops' KPIs are the same numbers."""
    from drillstring_sim import config as config_mod

    return kpis_from_config(record, config_mod.to_dict(cfg), t_start_s)


def _reduction(baseline: Any, controlled: Any) -> float:
    """``1 - controlled / baseline`` (NaN when either is not a finite number, or 0 / 0)."""
    try:
        b, c = float(baseline), float(controlled)
    except (TypeError, ValueError):
        return math.nan
    if not (math.isfinite(b) and math.isfinite(c)) or b == 0.0:
        return math.nan
    return 1.0 - c / b


def compare(baseline: Mapping[str, Any], controlled: Mapping[str, Any]) -> dict[str, Any]:
    """What the controlled run changed against one baseline: the relative reductions and
    whether the two turned at the same mean speed (within :data:`SPEED_MATCH_TOLERANCE`)."""
    b_speed = baseline["top_drive_speed_mean_rad_s"]
    c_speed = controlled["top_drive_speed_mean_rad_s"]
    mismatch = (c_speed - b_speed) / b_speed
    return {
        "speed_mismatch": mismatch,
        "same_speed": bool(abs(mismatch) <= SPEED_MATCH_TOLERANCE),
        "severity_reduction": _reduction(
            baseline["stick_slip_severity"], controlled["stick_slip_severity"]
        ),
        "stick_fraction_reduction": _reduction(
            baseline["stick_fraction"], controlled["stick_fraction"]
        ),
        "wob_heave_reduction": _reduction(
            baseline["wob_heave_amplitude_n"], controlled["wob_heave_amplitude_n"]
        ),
        "wob_std_reduction": _reduction(baseline["wob_std_n"], controlled["wob_std_n"]),
    }


def evaluate_targets(
    targets: Mapping[str, Any],
    controlled: Mapping[str, Any],
    comparisons: Sequence[tuple[str, Mapping[str, Any]]],
) -> dict[str, Any]:
    """Each target of a scenario (scenario.TARGETS) for one controlled run: ``{name: {value,
    bound, met}}``; a reduction target is evaluated against every baseline of
    ``comparisons`` ((baseline name, :func:`compare` result)) and met only if met against
    each."""
    out: dict[str, Any] = {}
    for name, bound in targets.items():
        kpi, kind, _ = TARGETS[name]
        if kind == "reduction":
            key = {"stick_slip_severity": "severity_reduction"}.get(kpi, "wob_heave_reduction")
            values = {base: float(cmp[key]) for base, cmp in comparisons}
            met = bool(values) and all(math.isfinite(v) and v >= bound for v in values.values())
            out[name] = {"value": values, "bound": bound, "met": met}
            continue
        value = controlled.get(kpi)
        if kind == "max":
            met = value is not None and math.isfinite(value) and value <= bound
        elif kind == "absmax":
            met = value is not None and math.isfinite(value) and abs(value) <= bound
        elif kind == "min":
            met = value is not None and math.isfinite(value) and value >= bound
        else:  # "true"
            met = value is True
        out[name] = {"value": value, "bound": bound, "met": bool(met)}
    return out

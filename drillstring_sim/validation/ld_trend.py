"""The paper's Section 2.8 (2) trend: stick time and slip time against ROP, Ledong wells (claim
``s2_8_ld_trend``).

The paper computes the stick ("viscous") and slip times of the drill-string for four wells of
Table 3 and compares them with the field ROP (Fig. 8): "the variation trend of viscous time is
negatively correlated with the variation trend of ROP, while the slippage time is positively
correlated"; it gives no numbers and no field data. We run the sweep
``config/sweeps/ld_wells.yaml`` (Table 3's wells, WOB and rotary speed ranges, 40 s each, the
detournay cutting law for the ROP) as validate cases and take Spearman's rank correlation over
all of them:

- stick time: the time the bit is stuck over the 40 s (``|bit speed| < 0.1 rad/s``, the
  initial wind-up included), ``metrics.stick_slip.stick_total_s``; slip time the rest of the
  record (``slip_total_s``): over a fixed record the two correlate with ROP with opposite
  signs by construction, so the paper's two statements are one test here;
- ROP: the mean of the model's ROP over the record (``metrics.drilling.rop_mean_m_s``).

The claim is the sign of each. Why it comes out as it does is in :func:`explain`: the rank
correlation at a fixed WOB (across rotary speeds and wells) and at a fixed rotary speed
(across WOB), and that of the stick time with the ROP "efficiency": the mean ROP over the
cutting law's value at the case's mean WOB and rotary speed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import cache
from pathlib import Path
from typing import Any

from drillstring_sim.analysis.metrics import metric_value

__all__ = [
    "NAME",
    "case_names",
    "case_tasks",
    "case_values",
    "evaluate",
    "explain",
    "is_ld_case",
    "plot_trend",
    "rows",
    "sweep_path",
]

NAME = "ld_wells"
SWEEP_FILE = "ld_wells.yaml"
WOB_KEY = "bit_rock.wob_static_n"
ROTARY_KEY = "top_drive.rotary_speed_rad_s"
RADIUS_KEY = "bit_rock.bit_radius_m"
DEPTH_KEY = "string.segments.0.length_m"


def sweep_path() -> Path:
    """``config/sweeps/ld_wells.yaml`` of the installed configuration."""
    from drillstring_sim.config import config_dir

    return config_dir() / "sweeps" / SWEEP_FILE


@cache
def _sweep() -> Any:
    from drillstring_sim.sweep.spec import load_sweep

    return load_sweep(sweep_path())


def _name(index: int) -> str:
    return f"{NAME}_{index:02d}"


@cache
def case_names() -> tuple[str, ...]:
    """The validate case names of the sweep's cases (``ld_wells_00`` ...), from the sweep
    file's blocks alone (the product of the zip rows and the grid lists: no configuration is
    built, so that the claims table can name them at import)."""
    import yaml

    data = yaml.safe_load(sweep_path().read_text(encoding="utf-8")) or {}
    n = 1
    zipped = data.get("zip") or {}
    if zipped:
        n *= len(next(iter(zipped.values())))
    for values in (data.get("grid") or {}).values():
        n *= len(values)
    if data.get("random"):
        n *= int(data["random"].get("samples", 1))
    return tuple(_name(i) for i in range(n))


def case_values() -> dict[str, dict[str, Any]]:
    """Each case's axis values and its cutting law's constants, by case name."""
    out = {}
    for c in _sweep().cases:
        pen = c.config["bit_rock"]["penetration"]
        out[_name(c.index)] = {
            **c.values,
            "drilling_strength_pa": float(pen["drilling_strength_pa"]),
            "contact_wob_n": float(pen["contact_wob_n"]),
        }
    return out


def case_tasks(overrides: Sequence[str] = (), duration_s: float | None = None) -> list[Any]:
    """The sweep's cases as validate tasks: the base case file with each case's overrides
    (then the command line's), each at its record length (Table 3's 40 s) unless
    ``duration_s`` (a shortened validate run)."""
    from drillstring_sim.validation.cases import CaseTask

    sweep = _sweep()
    tasks = [
        CaseTask(_name(c.index), str(sweep.base), (*c.overrides, *overrides), duration_s)
        for c in sweep.cases
    ]
    if [t.name for t in tasks] != list(case_names()):
        raise ValueError(f"{sweep_path()}: its cases are not numbered as counted")
    return tasks


def is_ld_case(name: str) -> bool:
    """A case name of this sweep (``ld_wells_NN``)."""
    return name.startswith(NAME + "_") and name[len(NAME) + 1 :].isdigit()


def rows(case_metrics: Mapping[str, Any]) -> list[dict[str, float]]:
    """One row per LD case that has metrics: its axis values and the trend's quantities."""
    values = case_values()
    out = []
    for name in case_names():
        m = case_metrics.get(name)
        if m is None:
            continue
        v = values[name]
        rop = metric_value(m, "drilling", "rop_mean_m_s")
        wob = metric_value(m, "wob", "mean")
        omega = float(v[ROTARY_KEY])
        radius = float(v[RADIUS_KEY])
        out.append(
            {
                "case": name,
                "depth_m": float(v[DEPTH_KEY]),
                "wob_n": float(v[WOB_KEY]),
                "rotary_rad_s": omega,
                "rop_m_s": rop,
                "stick_total_s": metric_value(m, "stick_slip", "stick_total_s"),
                "slip_total_s": metric_value(m, "stick_slip", "slip_total_s"),
                "stick_time_s": metric_value(m, "stick_slip", "stick_time_s"),
                "slip_time_s": metric_value(m, "stick_slip", "slip_time_s"),
                # the ROP over the cutting law's value at the mean WOB and the rotary speed
                "rop_efficiency": rop / law
                if (law := _law_rop(v, omega, wob, radius)) > 0
                else math.nan,
            }
        )
    return out


def _law_rop(v: Mapping[str, Any], omega: float, wob: float, radius: float) -> float:
    """The detournay law's ROP at a steady WOB and bit speed (docs/model.md)."""
    cut = max(0.0, wob - float(v["contact_wob_n"]))
    return omega * cut / (2.0 * math.pi * radius * float(v["drilling_strength_pa"]))


def _rho(rs: Sequence[Mapping[str, Any]], x: str, y: str) -> dict[str, float | int]:
    from drillstring_sim.sweep.report import rank_correlation

    return rank_correlation(rs, x, y)


def evaluate(case_metrics: Mapping[str, Any]) -> tuple[str, bool]:
    """The claim: stick time negatively, slip time positively rank-correlated with ROP."""
    rs = rows(case_metrics)
    stick = _rho(rs, "rop_m_s", "stick_total_s")
    slip = _rho(rs, "rop_m_s", "slip_total_s")
    ok = (
        math.isfinite(stick["rho"])
        and math.isfinite(slip["rho"])
        and stick["rho"] < 0.0
        and slip["rho"] > 0.0
    )
    text = (
        f"Spearman rho over {stick['n']} cases: stick time {stick['rho']:+.2f} "
        f"(p = {stick['p']:.2g}), slip time {slip['rho']:+.2f} (p = {slip['p']:.2g})"
    )
    return text, ok


def explain(case_metrics: Mapping[str, Any]) -> str:
    """Why the signs come out as they do, with the numbers of this run (the report's text)."""
    rs = rows(case_metrics)
    if not rs:
        return "The Ledong cases were not run."
    pooled = _rho(rs, "rop_m_s", "stick_total_s")
    by_wob = []
    for w in sorted({r["wob_n"] for r in rs}):
        group = [r for r in rs if r["wob_n"] == w]
        by_wob.append(f"{_rho(group, 'rop_m_s', 'stick_total_s')['rho']:+.2f} at {w / 1e3:g} kN")
    by_rot = []
    for o in sorted({r["rotary_rad_s"] for r in rs}):
        group = [r for r in rs if r["rotary_rad_s"] == o]
        by_rot.append(f"{_rho(group, 'rop_m_s', 'stick_total_s')['rho']:+.2f} at {o:g} rad/s")
    eff = _rho(rs, "rop_efficiency", "stick_total_s")
    cyc = _rho(rs, "rop_m_s", "stick_time_s")
    cyc_slip = _rho(rs, "rop_m_s", "slip_time_s")
    return (
        f"Over all {pooled['n']} cases the stick time rises with the ROP (rho "
        f"{pooled['rho']:+.2f}), the paper's sign reversed, and the slip time (the rest of the "
        "40 s) falls with it. The sweep mixes two effects. At a fixed WOB, across the rotary "
        f"speeds and the wells, the stick time falls as the ROP rises (rho {', '.join(by_wob)}): "
        "a faster rotary speed both drills faster and ends the stick-slip, the paper's trend. "
        "At a fixed rotary speed, across the WOB, it is the other way round (rho "
        f"{', '.join(by_rot)}): more WOB drills faster and sticks longer (the bit's friction "
        "torque grows with it). Pooled, the WOB's effect wins. The cost of sticking itself "
        "is there: the ROP over the cutting law's value at the case's mean WOB and rotary "
        f"speed falls as the stick time grows (rho {eff['rho']:+.2f}), because the "
        "rate-independent law (ROP = omega (W - W_f) / (2 pi a S)) cuts nothing while the bit "
        "stands and the bit's mean speed over a cycle is the rotary speed, so stick-slip "
        "costs ROP only through the time the bit is held (most of it the initial wind-up of "
        "a 40 s record). Per stick-slip cycle (the cases with complete cycles) the stick time "
        f"has rho {cyc['rho']:+.2f} and the slip time {cyc_slip['rho']:+.2f} (n = "
        f"{cyc['n']}). The paper compares with field ROP along four wells, whose WOB and "
        "rotary speed it does not give; a trend between wells where the rotary speed, not "
        "the WOB, varies would come out as the paper says. We keep Table 3's ranges and the "
        "law's defaults and report the difference; we do not tune to it."
    )


def plot_trend(case_metrics: Mapping[str, Any], path: Path) -> Path | None:
    """Stick and slip time against ROP (coloured by WOB) and the ROP efficiency against stick
    time: the report's figure for Fig. 8."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rs = rows(case_metrics)
    if not rs:
        return None
    fig, axs = plt.subplots(1, 3, figsize=(13.0, 3.8), dpi=100)
    wobs = sorted({r["wob_n"] for r in rs})
    markers = {o: m for o, m in zip(sorted({r["rotary_rad_s"] for r in rs}), "osD^v", strict=False)}
    for w in wobs:
        for o, mk in markers.items():
            g = [r for r in rs if r["wob_n"] == w and r["rotary_rad_s"] == o]
            if not g:
                continue
            colour = matplotlib.colormaps["viridis"](wobs.index(w) / max(1, len(wobs) - 1))
            label = f"{w / 1e3:g} kN, {o:g} rad/s"
            kw = {"color": colour, "marker": mk, "ls": "none", "ms": 5}
            axs[0].plot([r["rop_m_s"] * 3600 for r in g], [r["stick_total_s"] for r in g],
                        label=label, **kw)  # fmt: skip
            axs[1].plot([r["rop_m_s"] * 3600 for r in g], [r["slip_total_s"] for r in g], **kw)
            axs[2].plot([r["stick_total_s"] for r in g], [r["rop_efficiency"] for r in g], **kw)
    titles = (
        ("ROP (m/h)", "stick time in 40 s (s)", "stick time", ("rop_m_s", "stick_total_s")),
        ("ROP (m/h)", "slip time in 40 s (s)", "slip time", ("rop_m_s", "slip_total_s")),
        ("stick time in 40 s (s)", "ROP / the law's at mean WOB, rotary", "ROP efficiency",
         ("rop_efficiency", "stick_total_s")),
    )  # fmt: skip
    for ax, (xl, yl, what, (x, y)) in zip(axs, titles, strict=True):
        c = _rho(rs, x, y)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title(f"{what}: Spearman rho {c['rho']:+.2f} (n = {c['n']})", fontsize=9)
        ax.grid(True, alpha=0.3)
    axs[0].legend(fontsize=6, ncol=2)
    fig.suptitle("Ledong wells (Table 3): stick and slip time against ROP (cf. Fig. 8)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path

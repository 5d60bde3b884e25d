"""The paper's checkable claims (Section 3 and the Kyllingstad string of Section 2.8) as data.

A claim is data: id, section, figure, text, the paper's value, the tolerance, the cases it needs
(config/cases/<stem>.yaml, grouped by section in :data:`S3_1` ... :data:`S2_8`) and a function
of the per-case metrics (:func:`drillstring_sim.analysis.metrics.compute_metrics`, JSON form)
returning (our value as text, pass). :func:`evaluate_claims` evaluates :data:`CLAIMS` on the
metrics of the cases that ran: a claim whose cases were not run reads "not run"; one whose
metric is undefined (NaN) fails. The claims come from shared/ORACLES.md and the paper's Section 3
text; :data:`DISCUSSION` says why we differ where one fails (rendered by :mod:`.report`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from drillstring_sim.analysis.metrics import metric_value
from drillstring_sim.validation import ld_trend

Metrics = Mapping[str, Any]
CaseMetrics = Mapping[str, Metrics]

# Case file stems (config/cases/<stem>.yaml), grouped by the paper's section.
S3_1 = ("s3_1_without_compensator", "s3_1_with_compensator")
S3_2 = ("s3_2_case1_drift_only", "s3_2_case2_heave_only", "s3_2_case3_heave_and_drift")
S3_3 = ("s3_3_sl10", "s3_3_sl15", "s3_3_sl20")
S3_4 = ("s3_4_tl40", "s3_4_tl80", "s3_4_tl120")
S3_5 = ("s3_5_heave0_5", "s3_5_heave1_0", "s3_5_heave1_5")
S3_6 = ("s3_6_heave_period5_2", "s3_6_heave_period8_2", "s3_6_heave_period11_2")
S2_8 = ("s2_8_kyllingstad",)
ALL_CASES: tuple[str, ...] = S3_1 + S3_2 + S3_3 + S3_4 + S3_5 + S3_6 + S2_8

TREND_TOLERANCE = 0.30  # ORACLES.md: stick-slip trends and amplitudes within about 30 %
FREQUENCY_TOLERANCE = 0.05  # ORACLES.md: frequencies within 5 %
BIN_HZ_240 = 1.0 / 240.0


# ---------------------------------------------------------------------------------------------
# Metric accessors (all NaN-safe: a missing entry is NaN)


_get = metric_value


def component(m: Metrics, series: str, which: str, value: str = "bin_amp") -> float:
    """A forcing component (``which`` = heave | drift) of a spectrum series."""
    return _get(m, "spectra", series, "components", which, value)


def peaks(m: Metrics, series: str) -> list[dict[str, float]]:
    """The peak table of a spectrum series (largest first)."""
    try:
        return list(m["spectra"][series]["peaks"])
    except (KeyError, TypeError):
        return []


def largest_peak_in_band(m: Metrics, series: str, f_lo: float, f_hi: float) -> dict[str, float]:
    """The largest reported peak with bin frequency in ``[f_lo, f_hi]`` (empty dict if none)."""
    inside = [p for p in peaks(m, series) if f_lo <= p["bin_freq_hz"] <= f_hi]
    return max(inside, key=lambda p: p["bin_amp"]) if inside else {}


def dominant_peak(m: Metrics, series: str, f_min: float = 0.0) -> dict[str, float]:
    """The largest reported peak at or above ``f_min`` (empty dict if none)."""
    return largest_peak_in_band(m, series, f_min, math.inf)


def _fmt(x: float, unit: str = "", digits: int = 4) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{x:.{digits}g}{(' ' + unit) if unit else ''}"


def within(ours: float, ref: float, rel_tol: float) -> bool:
    """``|ours - ref| <= rel_tol * |ref|`` (False for NaN)."""
    return math.isfinite(ours) and abs(ours - ref) <= rel_tol * abs(ref)


def _increasing(values: Sequence[float]) -> bool:
    return all(math.isfinite(v) for v in values) and all(
        b > a for a, b in itertools.pairwise(values)
    )


# ---------------------------------------------------------------------------------------------
# Claims


Evaluation = tuple[str, bool]


@dataclass(frozen=True)
class Claim:
    """One checkable statement of the paper."""

    id: str
    section: str
    figure: str
    text: str
    paper: str
    tolerance: str
    cases: tuple[str, ...]
    evaluate: Callable[[CaseMetrics], Evaluation]


@dataclass
class ClaimResult:
    """A claim evaluated on the available case metrics."""

    claim: Claim
    ours: str
    status: str  # "pass" | "fail" | "not run" | "error"


def _per_case_value(
    cases: Sequence[str],
    value: Callable[[Metrics], float],
    ref: float,
    tol: float,
    unit: str = "",
    at_least: bool = False,
) -> Callable[[CaseMetrics], Evaluation]:
    """Every case's value within ``tol`` of ``ref`` (or, ``at_least``, >= ref*(1-tol))."""

    def evaluate(cm: CaseMetrics) -> Evaluation:
        vals = [value(cm[c]) for c in cases]
        if at_least:
            ok = all(math.isfinite(v) and v >= ref * (1.0 - tol) for v in vals)
        else:
            ok = all(within(v, ref, tol) for v in vals)
        return ", ".join(_fmt(v, unit) for v in vals), ok

    return evaluate


def _heave_wob_bin(m: Metrics) -> float:
    return component(m, "wob", "heave", "bin_amp")


def _heave_wob_true(m: Metrics) -> float:
    return component(m, "wob", "heave", "true_amp")


def _max_over_rotary(m: Metrics) -> float:
    return _get(m, "bit_speed", "max_over_rotary")


def _eval_wob_peaks(cm: CaseMetrics) -> Evaluation:
    texts, ok = [], True
    for c in S3_3:
        top2 = [p["bin_freq_hz"] for p in dominant_peaks_wob(cm[c])]
        texts.append("/".join(f"{f:.4f}" for f in top2) or "n/a")
        hit = all(any(abs(f - ref) <= BIN_HZ_240 + 1e-9 for f in top2) for ref in (0.0125, 0.0875))
        ok = ok and hit
    return "; ".join(texts) + " Hz", ok


def dominant_peaks_wob(m: Metrics, n: int = 2) -> list[dict[str, float]]:
    """The ``n`` largest WOB peaks below 0.3 Hz (where the paper's platform components lie)."""
    inside = [p for p in peaks(m, "wob") if p["bin_freq_hz"] <= 0.3]
    return sorted(inside, key=lambda p: -p["bin_amp"])[:n]


def _eval_drift_growth(cm: CaseMetrics) -> Evaluation:
    a = [component(cm[c], "wob", "drift", "true_amp") for c in S3_3]
    ratio = a[2] / a[0] if a[0] else float("nan")
    ok = _increasing(a) and math.isfinite(ratio) and ratio > 2.0
    return f"{', '.join(_fmt(x / 1e3, 'kN') for x in a)}; SL20/SL10 = {_fmt(ratio)}", ok


def _eval_topdisp_ratio(cm: CaseMetrics) -> Evaluation:
    d10 = _get(cm["s3_3_sl10"], "top_displacement", "max_abs")
    d20 = _get(cm["s3_3_sl20"], "top_displacement", "max_abs")
    ratio = d20 / d10 if d10 else float("nan")
    return f"{_fmt(ratio)} ({_fmt(d20, 'm')} / {_fmt(d10, 'm')})", within(
        ratio, 3.0, TREND_TOLERANCE
    )


def _eval_band_freq(
    cases: Sequence[str],
    series: str,
    ref_hz: float,
    band: tuple[float, float],
) -> Callable[[CaseMetrics], Evaluation]:
    """The dominant peak (in ``band``) has its true frequency within 5 % of ``ref_hz``."""

    def evaluate(cm: CaseMetrics) -> Evaluation:
        texts, ok = [], True
        for c in cases:
            dom = dominant_peak(cm[c], series, f_min=band[0])
            f_bin = float(dom.get("bin_freq_hz", math.nan))
            f = float(dom.get("true_freq_hz", math.nan))
            in_band = math.isfinite(f_bin) and band[0] <= f_bin <= band[1]
            texts.append(f"{_fmt(f_bin)} (true {_fmt(f)})")
            ok = ok and in_band and within(f, ref_hz, FREQUENCY_TOLERANCE)
        return ", ".join(texts) + " Hz", ok

    return evaluate


def _eval_has_peak(
    cases: Sequence[str],
    series: str,
    ref_hz: float,
) -> Callable[[CaseMetrics], Evaluation]:
    """Some reported peak has its true frequency within 5 % of ``ref_hz``."""

    def evaluate(cm: CaseMetrics) -> Evaluation:
        texts, ok = [], True
        for c in cases:
            near = [
                p
                for p in peaks(cm[c], series)
                if within(p["true_freq_hz"], ref_hz, FREQUENCY_TOLERANCE)
            ]
            if near:
                best = max(near, key=lambda p: p["bin_amp"])
                texts.append(f"{best['bin_freq_hz']:.4f} Hz (true {best['true_freq_hz']:.4f})")
            else:
                texts.append("none")
                ok = False
        return ", ".join(texts), ok

    return evaluate


def _eval_compensator(cm: CaseMetrics) -> Evaluation:
    without, with_ = cm["s3_1_without_compensator"], cm["s3_1_with_compensator"]
    wo_min = _get(without, "wob", "min")
    b_wo = _get(without, "events", "bounce_entries")
    r_wo = _get(without, "events", "reverse_entries")
    w_min = _get(with_, "wob", "min")
    b_w = _get(with_, "events", "bounce_entries")
    ok = b_wo > 0 and r_wo > 0 and b_w == 0 and w_min > 0
    text = (
        f"without: WOB min {_fmt(wo_min / 1e3, 'kN')}, {b_wo:.0f} bounce / {r_wo:.0f} reverse "
        f"entries; with: WOB min {_fmt(w_min / 1e3, 'kN')}, {b_w:.0f} bounce entries"
    )
    return text, ok


def _eval_heave_proportional(cm: CaseMetrics) -> Evaluation:
    a = [component(cm[c], "wob", "heave", "true_amp") for c in S3_5]
    r = [a[1] / a[0], a[2] / a[0]] if a[0] else [float("nan")] * 2
    ok = within(r[0], 2.0, TREND_TOLERANCE) and within(r[1], 3.0, TREND_TOLERANCE)
    return (f"{', '.join(_fmt(x / 1e3, 'kN') for x in a)}; ratios {_fmt(r[0])}, {_fmt(r[1])}"), ok


def _eval_heave15_reverse(cm: CaseMetrics) -> Evaluation:
    m = cm["s3_5_heave1_5"]
    neg = _get(m, "events", "negative_torque_entries")
    rev = _get(m, "events", "reverse_entries")
    ratio = _max_over_rotary(m)
    ok = neg > 0 and ratio >= 4.6 * (1.0 - TREND_TOLERANCE)
    return (
        f"{neg:.0f} negative-torque / {rev:.0f} reverse entries, max speed {_fmt(ratio)} x rotary"
    ), ok


def _eval_drift_period_wob(cm: CaseMetrics) -> Evaluation:
    a = [component(cm[c], "wob", "drift", "true_amp") for c in S3_4]
    ok = _increasing(a[::-1])
    return ", ".join(_fmt(x / 1e3, "kN") for x in a) + " (TL 40/80/120)", ok


def _eval_drift_period_topdisp(cm: CaseMetrics) -> Evaluation:
    d = [_get(cm[c], "top_displacement", "max_abs") for c in S3_4]
    return ", ".join(_fmt(x, "m") for x in d) + " (TL 40/80/120)", _increasing(d[::-1])


def _eval_bit_speed_012(cm: CaseMetrics) -> Evaluation:
    refs = (4.3, 5.42, 5.1)
    vals = [
        float(largest_peak_in_band(cm[c], "bit_speed", 0.10, 0.14).get("bin_amp", math.nan))
        for c in S3_4
    ]
    ok = all(within(v, r, TREND_TOLERANCE) for v, r in zip(vals, refs, strict=True))
    return ", ".join(_fmt(v, "rad/s") for v in vals), ok


def _eval_period_wob(cm: CaseMetrics) -> Evaluation:
    a = [component(cm[c], "wob", "heave", "true_amp") for c in S3_6]
    return ", ".join(_fmt(x / 1e3, "kN") for x in a) + " (T 5.2/8.2/11.2 s)", _increasing(a)


def _eval_heave_dominant(cases: Sequence[str]) -> Callable[[CaseMetrics], Evaluation]:
    def evaluate(cm: CaseMetrics) -> Evaluation:
        texts, ok = [], True
        for c in cases:
            dom = dominant_peak(cm[c], "bit_speed", f_min=0.02)
            f_heave = component(cm[c], "bit_speed", "heave", "bin_freq_hz")
            f = float(dom.get("bin_freq_hz", math.nan))
            texts.append(f"{_fmt(f)} (heave bin {_fmt(f_heave)})")
            ok = ok and math.isfinite(f) and abs(f - f_heave) <= BIN_HZ_240 + 1e-9
        return ", ".join(texts) + " Hz", ok

    return evaluate


def _eval_superposition(cm: CaseMetrics) -> Evaluation:
    c1, c2 = cm["s3_2_case1_drift_only"], cm["s3_2_case2_heave_only"]
    wob1, wob2 = _get(c1, "wob", "range"), _get(c2, "wob", "range")
    top1, top2 = _get(c1, "top_displacement", "range"), _get(c2, "top_displacement", "range")
    ok = wob2 > wob1 and top1 > top2
    return (
        f"WOB range drift-only {_fmt(wob1 / 1e3, 'kN')} vs heave-only "
        f"{_fmt(wob2 / 1e3, 'kN')}; top range {_fmt(top1, 'm')} vs {_fmt(top2, 'm')}"
    ), ok


def _eval_stroke_growth(cases: Sequence[str]) -> Callable[[CaseMetrics], Evaluation]:
    def evaluate(cm: CaseMetrics) -> Evaluation:
        s = [_get(cm[c], "stroke", "max_abs") for c in cases]
        return ", ".join(_fmt(x, "m") for x in s), _increasing(s)

    return evaluate


def _eval_kyllingstad(cm: CaseMetrics) -> Evaluation:
    m = cm["s2_8_kyllingstad"]
    vmax = _get(m, "bit_speed", "max")
    f = _get(m, "stick_slip", "frequency_hz")
    ok = within(vmax, 21.67, TREND_TOLERANCE) and within(f, 0.2, FREQUENCY_TOLERANCE)
    return f"max {_fmt(vmax, 'rad/s')}, stick-slip {_fmt(f, 'Hz')}", ok


CLAIMS: tuple[Claim, ...] = (
    Claim(
        "s3_1_compensator",
        "3.1",
        "Fig. 9",
        "Without the compensator the bit bounces (WOB = 0) and reverses; with it WOB stays > 0",
        "bounce + reversal without; WOB > 0 with",
        "qualitative",
        S3_1,
        _eval_compensator,
    ),
    Claim(
        "s3_2_superposition",
        "3.2",
        "Fig. 10",
        "Heave mainly drives WOB, slow drift mainly the top axial displacement",
        "WOB range: case 2 > case 1; top range: case 1 > case 2",
        "qualitative",
        S3_2,
        _eval_superposition,
    ),
    Claim(
        "s3_3_wob_heave_bin",
        "3.3",
        "Fig. 13",
        "WOB heave component read in the 0.0875 Hz bin of the 240 s spectrum (SL 10/15/20)",
        "7.53 kN",
        "15 %",
        S3_3,
        _per_case_value(S3_3, lambda m: _heave_wob_bin(m) / 1e3, 7.53, 0.15, "kN"),
    ),
    Claim(
        "s3_3_wob_heave_true",
        "3.3",
        "Fig. 13",
        "True amplitude of the WOB heave component (linear frequency-domain estimate)",
        "10.44 kN",
        "15 %",
        S3_3,
        _per_case_value(S3_3, lambda m: _heave_wob_true(m) / 1e3, 10.44, 0.15, "kN"),
    ),
    Claim(
        "s3_3_wob_peaks",
        "3.3",
        "Fig. 13",
        "The two main WOB components are at 0.0125 Hz (drift) and 0.0875 Hz (heave)",
        "0.0125 / 0.0875 Hz",
        "1 bin (1/240 Hz)",
        S3_3,
        _eval_wob_peaks,
    ),
    Claim(
        "s3_3_drift_growth",
        "3.3",
        "Fig. 13",
        "The WOB drift component grows faster than the drift amplitude",
        "increasing, SL20/SL10 > 2",
        "qualitative",
        S3_3,
        _eval_drift_growth,
    ),
    Claim(
        "s3_3_top_displacement",
        "3.3",
        "Fig. 12(a)",
        "Maximum top axial displacement for SL = 20 m is about 3 x that for SL = 10 m",
        "3",
        "30 %",
        S3_3,
        _eval_topdisp_ratio,
    ),
    Claim(
        "s3_3_stroke_growth",
        "3.3",
        "Fig. 12(b)",
        "The compensator stroke grows with the drift amplitude",
        "increasing",
        "qualitative",
        S3_3,
        _eval_stroke_growth(S3_3),
    ),
    Claim(
        "s3_3_bit_speed_max",
        "3.3",
        "Fig. 14(c)",
        "Maximum bit speed more than 18 rad/s, nearly 4 x the rotary speed",
        "3.6 x rotary (18 rad/s)",
        ">= -30 %",
        S3_3,
        _per_case_value(S3_3, _max_over_rotary, 3.6, TREND_TOLERANCE, at_least=True),
    ),
    Claim(
        "s3_3_bit_speed_freq",
        "3.3",
        "Fig. 14(d)-(f)",
        "Bit speed dominated by a component near 0.125 Hz",
        "0.125 Hz",
        "5 %",
        S3_3,
        _eval_band_freq(S3_3, "bit_speed", 0.125, (0.05, 1.0)),
    ),
    Claim(
        "s3_3_monitor_0663",
        "3.3",
        "Fig. 15(b)-(d)",
        "At 1250 m an additional component near 0.663 Hz",
        "0.663 Hz",
        "5 %",
        S3_3,
        _eval_has_peak(S3_3, "monitor_speed", 0.663),
    ),
    Claim(
        "s3_4_wob_heave_bin",
        "3.4",
        "Fig. 18",
        "WOB heave component in the 0.0875 Hz bin (TL 40/80/120)",
        "7.53 kN",
        "15 %",
        S3_4,
        _per_case_value(S3_4, lambda m: _heave_wob_bin(m) / 1e3, 7.53, 0.15, "kN"),
    ),
    Claim(
        "s3_4_wob_drift",
        "3.4",
        "Fig. 18",
        "The WOB drift component grows as the drift period decreases",
        "decreasing with TL",
        "qualitative",
        S3_4,
        _eval_drift_period_wob,
    ),
    Claim(
        "s3_4_top_displacement",
        "3.4",
        "Fig. 17(a)",
        "Maximum top axial displacement decreases as the drift period increases",
        "decreasing with TL",
        "qualitative",
        S3_4,
        _eval_drift_period_topdisp,
    ),
    Claim(
        "s3_4_bit_speed_012",
        "3.4",
        "Fig. 19(d)-(f)",
        "Largest bit-speed amplitude around 0.12 Hz (TL 40/80/120)",
        "4.3, 5.42, 5.1 rad/s",
        "30 %",
        S3_4,
        _eval_bit_speed_012,
    ),
    Claim(
        "s3_5_heave_proportional",
        "3.5",
        "Fig. 23",
        "The WOB heave component is proportional to the heave amplitude (0.5/1.0/1.5 m)",
        "ratios 2, 3",
        "30 %",
        S3_5,
        _eval_heave_proportional,
    ),
    Claim(
        "s3_5_stroke_growth",
        "3.5",
        "Fig. 22(b)",
        "The compensator stroke grows with the heave amplitude",
        "increasing",
        "qualitative",
        S3_5,
        _eval_stroke_growth(S3_5),
    ),
    Claim(
        "s3_5_heave15_reverse",
        "3.5",
        "Fig. 24(a)-(c)",
        "At 1.5 m heave the torque on bit turns negative and the speed exceeds 4.6 x rotary",
        "TOB < 0; 4.6 x rotary (23 rad/s)",
        ">= -30 %",
        ("s3_5_heave1_5",),
        _eval_heave15_reverse,
    ),
    Claim(
        "s3_5_bit_speed_heave",
        "3.5",
        "Fig. 24(e)-(f)",
        "At 1.0 and 1.5 m heave the largest bit-speed component is at the heave frequency",
        "0.0875 Hz",
        "1 bin",
        ("s3_5_heave1_0", "s3_5_heave1_5"),
        _eval_heave_dominant(("s3_5_heave1_0", "s3_5_heave1_5")),
    ),
    Claim(
        "s3_6_wob_heave_period",
        "3.6",
        "Fig. 28",
        "The WOB heave component decreases as the heave period decreases",
        "increasing with T",
        "qualitative",
        S3_6,
        _eval_period_wob,
    ),
    Claim(
        "s3_6_bit_speed_heave",
        "3.6",
        "Fig. 29(d)-(f)",
        "The largest bit-speed component is at the heave frequency",
        "1/T",
        "1 bin",
        S3_6,
        _eval_heave_dominant(S3_6),
    ),
    Claim(
        "s2_8_kyllingstad",
        "2.8",
        "Fig. 7(a)",
        "Kyllingstad & Nessjoen string: field max bit speed 21.67 rad/s; paper's model "
        "stick-slip 0.2 Hz (field 0.19 Hz)",
        "21.67 rad/s; 0.2 Hz",
        "30 %; 5 %",
        S2_8,
        _eval_kyllingstad,
    ),
    Claim(
        "s2_8_ld_trend",
        "2.8 (2)",
        "Fig. 8",
        "Ledong wells (Table 3): stick time negatively correlated with ROP, slip time "
        "positively (config/sweeps/ld_wells.yaml: 4 wells x WOB 30-180 kN x 5.23-13.39 rad/s, "
        "40 s each, detournay law)",
        "stick time: negative; slip time: positive (no numbers)",
        "the sign of Spearman's rho over all the cases",
        ld_trend.case_names(),
        ld_trend.evaluate,
    ),
)


# Why we differ from the paper where a claim fails (rendered under "Where we differ"). Each entry
# was investigated as the issue asks: the physics of the model, and the sensitivity study below.
# An entry may be a function of the case metrics: its numbers are then this run's.
DISCUSSION: dict[str, str | Callable[[CaseMetrics], str]] = {
    "s2_8_ld_trend": ld_trend.explain,
    "s3_6_wob_heave_period": (
        "Our heave component of WOB grows as the heave period shortens, the opposite of the "
        "paper's sentence. With the compensator the heave reaches the bit through the gas "
        "spring (k_T = 21.4 kN/m) in series with the string and the rock: quasi-statically "
        "1.5 m x 19.9 kN/m (the series stiffness of ORACLES.md) = 29.8 kN, amplified by the "
        "first axial mode of the compensated string (0.522 Hz, ORACLES.md) as "
        "1 / (1 - (f / 0.522 Hz)^2) = 1.03, 1.06 and 1.16 at 11.2, 8.2 and 5.2 s, i.e. 30.7, "
        "31.5 and 34.5 kN; the simulated 31.1, 32.1 and 36.0 kN follow that single-mode "
        "estimate (the damper B |s_dot|^0.52 adds a little more at the faster heave). A WOB "
        "component that falls with the period would need a compensator whose force falls with "
        "frequency, which A25 with the Table 4 values is not; the paper gives no numbers for "
        "Fig. 28 to compare with. We keep the paper's parameters and report the difference."
    ),
    "s2_8_kyllingstad": (
        "The maximum bit speed (21.96 rad/s against the field's 21.67 rad/s) agrees; the "
        "stick-slip frequency does not: about 0.10 Hz against the paper's 0.2 Hz. The first "
        "torsional natural frequency of the Table 1 string (7,000 m of drill pipe and 100 m "
        "of BHA), computed by the model, is 0.101 Hz with the bit free and 0.219 Hz with the "
        "bit stuck (c / 4L and c / 2L of a 7.1 km steel string: 0.11 and 0.22 Hz). Torsional "
        "stick-slip of such a string runs at or somewhat below the bit-free fundamental, "
        "because each slip phase is about half a cycle of that mode; 0.2 Hz is the stuck-bit "
        "mode, which the bit only has while it sticks. The values Table 1 omits (WOB, bit "
        "radius, friction) and the numerical choices (dt, V_d, damping, element length) are "
        "varied in the sensitivity study below; none of them moves the stick-slip frequency "
        "towards 0.2 Hz, so we do not tune them. The paper does not state how its 0.2 Hz was "
        "read from Fig. 7(a)."
    ),
}


def evaluate_claims(
    case_metrics: CaseMetrics, claims: Sequence[Claim] = CLAIMS
) -> list[ClaimResult]:
    """Evaluate every claim whose cases are all present in ``case_metrics``."""
    results: list[ClaimResult] = []
    for claim in claims:
        if not all(c in case_metrics for c in claim.cases):
            missing = [c for c in claim.cases if c not in case_metrics]
            shown = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" * (len(missing) > 3))
            results.append(ClaimResult(claim, f"missing {shown}", "not run"))
            continue
        try:
            ours, ok = claim.evaluate(case_metrics)
        except Exception as exc:
            results.append(ClaimResult(claim, f"{type(exc).__name__}: {exc}", "error"))
            continue
        results.append(ClaimResult(claim, ours, "pass" if ok else "fail"))
    return results


__all__ = [
    "ALL_CASES",
    "CLAIMS",
    "DISCUSSION",
    "Claim",
    "ClaimResult",
    "evaluate_claims",
]

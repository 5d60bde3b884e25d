"""``drillstring-sim analyze``.

``analyze BAG [--out DIR] [--heave-period S]``: figures (PNG) and ``metrics.json`` of one bag.
(``validate`` is :mod:`drillstring_sim.validation.cli`.)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

METRICS_FILE = "metrics.json"


def positive_float(text: str) -> float:
    """argparse type: a number > 0."""
    value = float(text)
    if not value > 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def run_label(bag: Path) -> str:
    """The run's name for legends and titles: the folder a run wrote (``runs/X/bag`` of
    ``drillstring-sim run`` -> ``X``, ``DIR/controlled/<stamp>`` of ``hil`` -> ``controlled
    <stamp>``), the node's bag folder (``bags/<stamp>``) or a bare ``.mcap`` file's stem."""
    bag = Path(bag).resolve()
    if bag.suffix == ".mcap":
        if (bag.parent / "metadata.yaml").is_file():
            bag = bag.parent  # a bag folder's own file: name the folder
        else:
            return bag.stem
    if bag.name == "bag":  # drillstring-sim run's layout: the run is the folder above
        return bag.parent.name
    return bag.name


def analyze(
    bag: Path,
    out_dir: Path | None = None,
    heave_period_s: float | None = None,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
) -> dict[str, Any]:
    """Analyse one bag: write the figures and metrics.json; returns the metrics (JSON form)
    with ``figures_dir`` (where the figures went). ``t_start_s`` / ``t_end_s``: the window, in
    seconds from the record's start (the model time of an offline run; a live node's bag
    counts from its first period, whatever its stamps' epoch)."""
    from drillstring_sim.analysis.figures import figures_for_record
    from drillstring_sim.analysis.loader import load_record
    from drillstring_sim.analysis.metrics import compute_metrics, to_json

    record = load_record(bag)
    bag = Path(bag)
    out = Path(out_dir) if out_dir is not None else bag.parent / (bag.stem + "_analysis")
    out.mkdir(parents=True, exist_ok=True)
    start = record.start_s
    lo = None if t_start_s is None else start + t_start_s
    hi = None if t_end_s is None else start + t_end_s
    metrics = compute_metrics(record, heave_period_s=heave_period_s, t_start_s=lo, t_end_s=hi)
    period = metrics["record"]["heave_period_s"]
    window = record.window(lo, hi)
    paths = figures_for_record(window, out, heave_period_s=period, label=run_label(bag))
    metrics["record"]["start_s"] = start  # the record's origin on its stamps' time base
    metrics["record"]["window_from_start_s"] = [
        metrics["record"]["t_start_s"] - start,
        metrics["record"]["t_end_s"] - start,
    ]
    metrics["figures"] = {name: p.name for name, p in sorted(paths.items())}
    metrics["figures_dir"] = str(out)
    metrics["record"]["missing_topics"] = record.meta.get("missing_topics", [])
    data = to_json(metrics)
    (out / METRICS_FILE).write_text(json.dumps(data, indent=1) + "\n")
    return data


def _g(x: Any, fmt: str = ".3g", unit: str = "") -> str:
    """A metric for a person: rounded, with its unit; "n/a" for a missing one (None)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return "n/a"
    return f"{format(x, fmt)}{' ' + unit if unit else ''}"


def _run_analyze(args: argparse.Namespace) -> int:
    from drillstring_sim.analysis.loader import RecordError
    from drillstring_sim.bag import BagError

    try:
        data = analyze(Path(args.bag), args.out, args.heave_period, args.t_start, args.t_end)
    except (RecordError, BagError, FileNotFoundError, ValueError) as exc:
        print(f"analyze: {exc}", file=sys.stderr)
        return 1
    rec = data["record"]
    ss = data["stick_slip"]
    ev = data["events"]
    win = rec["window_from_start_s"]
    print(
        f"analyze: {rec['samples']} samples, {_g(rec['duration_s'], '.1f', 's')} "
        f"(t = {_g(win[0], '.2f')} .. {_g(win[1], '.2f')} s from the record's start), "
        f"bin {_g(rec['frequency_resolution_hz'], '.3g', 'Hz')}"
    )
    for name, unit, scale in (("wob", "kN", 1e-3), ("bit_speed", "rad/s", 1.0)):
        pk = data["spectra"][name]["peaks"][:3]
        text = ", ".join(
            f"{p['bin_freq_hz']:.4f} Hz (true {p['true_freq_hz']:.4f} Hz, "
            f"{_g(p['true_amp'] * scale, '.3g', unit)})"
            for p in pk
        )
        print(f"  {name.replace('_', ' ')} peaks: {text or 'n/a'}")
    cycles = (
        f"{ss['cycles']} cycles (stick {_g(ss['stick_time_s'], '.2f', 's')}, slip "
        f"{_g(ss['slip_time_s'], '.2f', 's')} per cycle)"
        if ss["cycles"]
        else "no complete cycle"
    )
    fraction = ss["stick_fraction"]
    print(
        f"  stick-slip: {cycles}, bit in stick "
        f"{_g(None if fraction is None else 100 * fraction, '.1f')} % of the time, severity "
        f"{_g(ss['severity'], '.2f')}"
    )
    bit, wob, stroke = data["bit_speed"], data["wob"], data["stroke"]
    print(
        f"  bit speed {_g(bit['min'], '.2f')} .. {_g(bit['max'], '.2f')} rad/s (max "
        f"{_g(bit['max_over_rotary'], '.2f')} x rotary); WOB {_g(_k(wob['min']), '.1f')} .. "
        f"{_g(_k(wob['max']), '.1f')} kN; stroke range {_g(stroke['range'], '.3f', 'm')}"
    )
    print(
        f"  events: {ev['bounce_entries']} bit bounce, {ev['reverse_entries']} reverse rotation,"
        f" {ev['negative_torque_entries']} negative torque on bit"
    )
    dr = data.get("drilling")
    if dr:  # a record with the drilling topics (issue 19)
        print(
            f"  drilling: ROP mean {_g(_h(dr['rop_mean_m_s']), '.2f', 'm/h')}, max "
            f"{_g(_h(dr['rop_max_m_s']), '.2f', 'm/h')}; drilled "
            f"{_g(dr['depth_drilled_m'], '.3f', 'm')}; cutting "
            f"{_g(None if dr['cutting_fraction'] is None else 100 * dr['cutting_fraction'], '.1f')}"
            f" % of the time; MSE mean {_g(_k(_k(dr['mse_mean_pa'])), '.3g', 'MPa')}"
        )
    print(f"  {len(data['figures'])} figures (PNG) and {METRICS_FILE} in {data['figures_dir']}")
    return 0


def _k(x: Any) -> Any:
    return x * 1e-3 if isinstance(x, (int, float)) and not isinstance(x, bool) else x


def _h(x: Any) -> Any:  # m/s -> m/h
    return x * 3600.0 if isinstance(x, (int, float)) and not isinstance(x, bool) else x


def register(subparsers: Any) -> None:
    """Add the ``analyze`` sub-command."""
    p = subparsers.add_parser(
        "analyze",
        help="figures and metrics.json of a bag",
        description="Time histories, 240 s-style amplitude spectra, phase portraits, Poincaré "
        "maps, lateral profiles and stick-slip metrics of a bag written by "
        "`drillstring-sim run` or the live node.",
    )
    p.add_argument("bag", help="bag folder or .mcap file")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: <bag>_analysis beside the bag)",
    )
    p.add_argument(
        "--heave-period",
        type=positive_float,
        default=None,
        metavar="S",
        help="Poincaré sampling / heave period in s (default: from the applied heave input)",
    )
    p.add_argument(
        "--t-start",
        type=float,
        default=None,
        metavar="S",
        help="analyse from this time (s from the record's start)",
    )
    p.add_argument(
        "--t-end",
        type=float,
        default=None,
        metavar="S",
        help="analyse up to this time (s from the record's start)",
    )
    p.set_defaults(func=_run_analyze)

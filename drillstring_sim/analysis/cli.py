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


def analyze(
    bag: Path,
    out_dir: Path | None = None,
    heave_period_s: float | None = None,
    t_start_s: float | None = None,
    t_end_s: float | None = None,
) -> dict[str, Any]:
    """Analyse one bag: write the figures and metrics.json; returns the metrics (JSON form)."""
    from drillstring_sim.analysis.figures import figures_for_record
    from drillstring_sim.analysis.loader import load_record
    from drillstring_sim.analysis.metrics import compute_metrics, to_json

    record = load_record(bag)
    bag = Path(bag)
    out = Path(out_dir) if out_dir is not None else bag.parent / (bag.stem + "_analysis")
    out.mkdir(parents=True, exist_ok=True)
    metrics = compute_metrics(
        record, heave_period_s=heave_period_s, t_start_s=t_start_s, t_end_s=t_end_s
    )
    period = metrics["record"]["heave_period_s"]
    window = record.window(t_start_s, t_end_s)
    paths = figures_for_record(window, out, heave_period_s=period, label=Path(bag).name)
    metrics["figures"] = {name: p.name for name, p in sorted(paths.items())}
    metrics["record"]["missing_topics"] = record.meta.get("missing_topics", [])
    data = to_json(metrics)
    (out / METRICS_FILE).write_text(json.dumps(data, indent=1) + "\n")
    return data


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
    print(
        f"analyze: {rec['samples']} samples, {rec['duration_s']:.1f} s, "
        f"{len(data['figures'])} figures"
    )
    for name in ("wob", "bit_speed", "monitor_speed"):
        pk = data["spectra"][name]["peaks"][:3]
        text = ", ".join(f"{p['bin_freq_hz']:.4f} Hz (true {p['true_freq_hz']:.4f})" for p in pk)
        print(f"  {name} peaks: {text or 'n/a'}")
    print(
        f"  stick-slip: {ss['cycles']} cycles, stick {ss['stick_time_s']} s, slip "
        f"{ss['slip_time_s']} s per cycle, severity {ss['severity']}"
    )
    print(
        f"  events: {ev['bounce_entries']} bounce, {ev['reverse_entries']} reverse; max bit "
        f"speed {data['bit_speed']['max_over_rotary']} x rotary; stroke range "
        f"{data['stroke']['range']} m"
    )
    return 0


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
        "--t-start", type=float, default=None, metavar="S", help="analyse from this time (s)"
    )
    p.add_argument(
        "--t-end", type=float, default=None, metavar="S", help="analyse up to this time (s)"
    )
    p.set_defaults(func=_run_analyze)

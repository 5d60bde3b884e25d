"""``drillstring-sim validate``: run the paper's Section 3 cases and check the paper's claims.

``validate [--cases ...] [--out DIR] [--jobs 2 | --scheduler ADDRESS] [--duration S]
[--set key=value ...] [--sensitivity [--sensitivity-cases ...] [--sensitivity-duration S]]``:
run the paper's Section 3 cases (``--cases none``: none) and the sensitivity variants as Dask
tasks, and write docs/validation.md with its figures.

The cases are the YAML files of ``config/cases/`` (:func:`drillstring_sim.config.cases_dir`).
Each is run with the runner (:func:`drillstring_sim.runner.simulate`) as a Dask task
(:mod:`.cases`, the machinery of ``drillstring-sim sweep``, :mod:`drillstring_sim.sweep.cluster`:
a LocalCluster of 2 single-threaded worker processes by default, or a running cluster given by
``--scheduler``), its outputs are reduced to a record and to the metrics of
:func:`drillstring_sim.analysis.metrics.compute_metrics`, and the claims of
:data:`.claims.CLAIMS` (from shared/ORACLES.md and the paper's Section 3 text) are evaluated on
the metrics. The report (:mod:`.report`) is ``docs/validation.md`` with figures under
``docs/validation/``, each captioned with the paper's figure number.

With ``--sensitivity`` the variants of :mod:`.sensitivity` (one open choice moved at a time
on a base case) run in the same worker pool and fill the report's "Sensitivity" section.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from drillstring_sim.analysis.cli import positive_float
from drillstring_sim.validation import ld_trend
from drillstring_sim.validation import sensitivity as sens
from drillstring_sim.validation.cases import CaseTask, find_cases, run_tasks
from drillstring_sim.validation.claims import ClaimResult
from drillstring_sim.validation.report import default_docs_dir, write_report


def validate_main(
    cases: Sequence[str] | None,
    out_dir: Path | None,
    jobs: int,
    duration_s: float | None,
    overrides: Sequence[str],
    log: Callable[[str], None] = print,
    sensitivity: bool = False,
    sensitivity_cases: Sequence[str] | None = None,
    sensitivity_duration_s: float | None = None,
    scheduler: str | None = None,
) -> int:
    """Entry of ``drillstring-sim validate``: run, report; exit 0 iff no case errored.

    The runs are Dask tasks: on a LocalCluster of ``jobs`` workers, or on the running cluster
    at ``scheduler``.

    ``cases`` ``["none"]``: no claim cases; None: every case file and the Ledong sweep of
    claim ``s2_8_ld_trend`` (:mod:`.ld_trend`), which ``"ld_wells"`` among ``cases`` names.
    ``sensitivity``: also run the variants of
    :data:`.sensitivity.SENSITIVITY_VARIANTS` for ``sensitivity_cases`` (default: all bases) at
    ``sensitivity_duration_s`` (default: each base case's record length) in the same worker
    pool, save them to ``validation/sensitivity.json`` and report them in the "Sensitivity"
    section. Without claim cases only that section of an existing validation.md is replaced;
    without ``sensitivity`` the section is rebuilt from the saved results, if any.
    """
    from drillstring_sim.config import cases_dir

    # the Ledong sweep (claim s2_8_ld_trend) runs with every case, or when named
    ld_requested = cases is not None and ld_trend.NAME in cases
    if ld_requested:
        cases = [c for c in cases if c != ld_trend.NAME] or ["none"]
    run_ld = ld_requested or cases is None
    no_cases = cases is not None and [c.lower() for c in cases] == ["none"]
    if no_cases and not sensitivity and not run_ld:
        raise FileNotFoundError("--cases none runs nothing without --sensitivity")
    paths = [] if no_cases else find_cases(cases, cases_dir())
    bases = list(sensitivity_cases or sens.DEFAULT_BASES) if sensitivity else []
    docs = default_docs_dir() if out_dir is None else out_dir
    out_md = docs / "validation.md"
    fig_dir = docs / "validation"
    tasks = [CaseTask(p.stem, str(p), tuple(overrides), duration_s) for p in paths]
    if run_ld:
        tasks += ld_trend.case_tasks(overrides, duration_s)
        no_cases = False
    sens_tasks = sens.base_tasks(bases, cases_dir(), overrides, sensitivity_duration_s)
    # A baseline variant identical to a claim run (same file, overrides and duration) reuses it.
    reused = {
        t.name: t.path
        for t in sens_tasks
        if t.name.endswith("@baseline")
        and any(
            c.path == t.path and c.overrides == t.overrides and c.duration_s == t.duration_s
            for c in tasks
        )
    }
    tasks += [t for t in sens_tasks if t.name not in reused]
    log(
        f"validate: {len(paths)} case(s), {len(sens_tasks)} sensitivity variant(s) of "
        f"{', '.join(bases) or 'no case'} ({len(reused)} reused), "
        f"{scheduler or str(jobs) + ' local worker(s)'}, duration "
        f"{duration_s if duration_s is not None else 'from case files'} s -> {out_md}"
    )
    runs = run_tasks(tasks, jobs, log, scheduler)
    for name, run in runs.items():
        if ld_trend.is_ld_case(name):
            run.record = None  # the trend needs the metrics only: free the memory
    for name, path in reused.items():
        runs[name] = runs[Path(path).stem]
    case_runs = {n: r for n, r in runs.items() if "@" not in n}
    command = "drillstring-sim validate " + " ".join(sys.argv[2:]) if len(sys.argv) > 1 else ""

    results_path = fig_dir / sens.RESULTS_FILE
    section: str | None
    if sensitivity:
        sens_results = sens.collect(bases, runs, cases_dir(), overrides, sensitivity_duration_s)
        sens.save_results(results_path, sens_results, command)
        for name in [n for n in runs if "@" in n and n not in reused]:
            runs[name].record = None  # reduced to the table: free the memory before the figures
        section = sens.sensitivity_section(
            sens_results, command, time.strftime("%Y-%m-%d %H:%M %Z")
        )
        for res in sens_results:
            for row in res["rows"]:
                state = "error: " + row["error"] if row["error"] else "ok"
                log(f"  sensitivity {res['case']} {row['label']}: {state}")
    else:
        section = sens.section_from_saved(results_path)

    results: list[ClaimResult] = []
    if no_cases and section is not None:
        old = out_md.read_text() if out_md.is_file() else "# Validation against the paper\n"
        out_md.parent.mkdir(parents=True, exist_ok=True)
        out_md.write_text(sens.replace_section(old, section))
    else:
        results = write_report(
            case_runs, out_md, fig_dir, command, duration_s, overrides, sensitivity=section
        )
    for r in results:
        log(f"  {r.status:7s} {r.claim.id}: {r.ours}")
    failed = [n for n, r in runs.items() if r.error]
    log(
        f"wrote {out_md} ({sum(r.status == 'pass' for r in results)}/{len(results)} claims "
        f"pass; {len(failed)} run error(s))"
    )
    return 1 if failed else 0


def _run_validate(args: argparse.Namespace) -> int:
    from drillstring_sim.sweep.cluster import ClusterError

    try:
        return validate_main(
            args.cases,
            args.out,
            args.jobs,
            args.duration,
            args.set or [],
            sensitivity=args.sensitivity,
            sensitivity_cases=args.sensitivity_cases,
            sensitivity_duration_s=args.sensitivity_duration,
            scheduler=args.scheduler,
        )
    except (FileNotFoundError, ClusterError) as exc:
        print(f"validate: {exc}", file=sys.stderr)
        return 1


def register(subparsers: Any) -> None:
    """Add the ``validate`` sub-command."""
    v = subparsers.add_parser(
        "validate",
        help="run the paper's cases and write docs/validation.md",
        description="Run the Section 3 cases of config/cases/ in parallel as Dask tasks, "
        "evaluate the "
        "paper's claims and write docs/validation.md with figures.",
    )
    v.add_argument(
        "--cases",
        nargs="*",
        default=None,
        metavar="CASE",
        help="case names (file stems, prefixes) or YAML paths; default: all, and the "
        "Ledong sweep of claim s2_8_ld_trend (name it 'ld_wells' to run it with others); "
        "'none': no claim cases (with --sensitivity: only the Sensitivity section of an "
        "existing validation.md is replaced)",
    )
    v.add_argument(
        "--out",
        type=Path,
        default=None,
        help="docs folder receiving validation.md and validation/ (default: docs/)",
    )
    v.add_argument(
        "--jobs",
        type=int,
        default=2,
        help="worker processes of the Dask LocalCluster (default 2; unused with --scheduler)",
    )
    v.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the cases on the running Dask cluster at ADDRESS (e.g. tcp://host:8786) "
        "instead of a LocalCluster; see docs/sweeps.md",
    )
    v.add_argument(
        "--duration",
        type=positive_float,
        default=None,
        metavar="S",
        help="simulated seconds per case (default: the case's record length)",
    )
    v.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="config override applied to every case, e.g. "
        "numerics.element_length_m=50 (repeatable); applied to the sensitivity variants "
        "too, before each variant's own overrides",
    )
    v.add_argument(
        "--sensitivity",
        action="store_true",
        help="also run the sensitivity variants (time step, V_d, damping, element length; "
        "WOB and bit radius for the Kyllingstad string) and report them",
    )
    v.add_argument(
        "--sensitivity-cases",
        nargs="+",
        default=None,
        metavar="CASE",
        help="base cases of the sensitivity study (default: s3_3_sl15 s2_8_kyllingstad)",
    )
    v.add_argument(
        "--sensitivity-duration",
        type=positive_float,
        default=None,
        metavar="S",
        help="simulated seconds per sensitivity variant (default: the base case's record "
        "length, 240 s for s3_3_sl15, 120 s for s2_8_kyllingstad)",
    )
    v.set_defaults(func=_run_validate)

"""Sweep outputs: per-case files as each case finishes, and the one-row-per-case table.

Layout of a sweep folder ``DIR``::

    DIR/sweep.json                 the sweep as run: base, axes, overrides, every case's values
    DIR/cases/<case_id>/result.json  the case's row with its summary and metrics (written last:
                                     its presence means "done", which --resume relies on)
    DIR/cases/<case_id>/summary.json the offline runner's summary keys
    DIR/cases/<case_id>/metrics.json the analysis metrics (compute_metrics) + top_tension
    DIR/cases/<case_id>/bag/         with --bags only
    DIR/results.parquet, results.csv one row per case: index, case_id, the axis values, status,
                                     error, wall_s, cpu_s (CPU time of the case's thread),
                                     worker, then summary.* and metrics.* columns

Columns ``summary.<key>`` and ``metrics.<key>`` are the nested numbers flattened with dots
(``metrics.stick_slip.severity``, ``metrics.spectra.wob.components.heave.true_amp``); lists
(spectral peak tables) stay in the case's JSON files only.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

CASES_DIR = "cases"
RESULT_FILE = "result.json"
SUMMARY_FILE = "summary.json"
METRICS_FILE = "metrics.json"
MANIFEST_FILE = "sweep.json"
TABLE_PARQUET = "results.parquet"
TABLE_CSV = "results.csv"
FIXED_COLUMNS = ("index", "case_id")
STATUS_COLUMNS = ("status", "error", "wall_s", "cpu_s", "worker")
# a controller sweep's rows also have ``controlled`` and the kpis.* / baseline.kpis.* columns


def case_dir(out_dir: Path, case_id: str) -> Path:
    """``DIR/cases/<case_id>``."""
    return Path(out_dir) / CASES_DIR / case_id


def flatten(value: Any, prefix: str) -> dict[str, Any]:
    """Numbers, booleans and strings of a nested mapping as ``prefix.a.b`` columns."""
    out: dict[str, Any] = {}
    if isinstance(value, Mapping):
        for k, v in value.items():
            out.update(flatten(v, f"{prefix}.{k}"))
    elif isinstance(value, bool | int | str) or value is None:
        out[prefix] = value
    elif isinstance(value, float):
        out[prefix] = value if math.isfinite(value) else None
    return out


def make_row(
    index: int, case_id: str, values: Mapping[str, Any], result: Mapping[str, Any]
) -> dict[str, Any]:
    """The table row of one finished case."""
    row: dict[str, Any] = {"index": index, "case_id": case_id}
    row.update(values)
    row["status"] = result.get("status")
    row["error"] = result.get("error") or ""
    row["wall_s"] = result.get("wall_s")
    row["cpu_s"] = result.get("cpu_s")
    row["worker"] = result.get("worker") or ""
    summary = dict(result.get("summary") or {})
    summary.pop("conventions", None)
    for key in ("version", "config", "bag", "overrides", "error"):
        summary.pop(key, None)  # the same for every case, or already in the row
    row.update(flatten(summary, "summary"))
    metrics = dict(result.get("metrics") or {})
    metrics.pop("figures", None)
    row.update(flatten(metrics, "metrics"))
    if "controlled" in result:  # a controller sweep's case: its KPIs (hil) and its kind
        row["controlled"] = bool(result["controlled"])
        row.update(flatten(dict(result.get("kpis") or {}), "kpis"))
    return row


def join_baselines(rows: Iterable[Mapping[str, Any]], config_ids: Mapping[str, str]) -> list:
    """A controller sweep's rows, each controlled one with its baseline's KPIs beside its own
    (``baseline.kpis.<name>``: the uncontrolled case of the same configuration, ``config_ids``:
    case_id -> config_id); rows without a baseline are returned as they are."""
    rows = [dict(r) for r in rows]
    baselines = {config_ids.get(str(r["case_id"])): r for r in rows if r.get("controlled") is False}
    for r in rows:
        base = baselines.get(config_ids.get(str(r["case_id"])))
        if r.get("controlled") is True and base is not None:
            for key, value in base.items():
                if key.startswith("kpis."):
                    r["baseline." + key] = value
    return rows


def _write_json(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    tmp.replace(path)


def write_case(out_dir: Path, row: Mapping[str, Any], result: Mapping[str, Any]) -> Path:
    """Write a finished case's summary.json, metrics.json and (last) result.json."""
    d = case_dir(out_dir, str(row["case_id"]))
    if result.get("summary") is not None:
        _write_json(d / SUMMARY_FILE, result["summary"])
    if result.get("metrics") is not None:
        _write_json(d / METRICS_FILE, result["metrics"])
    _write_json(d / RESULT_FILE, {"row": dict(row), **dict(result)})
    return d / RESULT_FILE


def read_case(out_dir: Path, case_id: str) -> dict[str, Any] | None:
    """A case's saved result.json (None when absent or unreadable: the case runs again)."""
    path = case_dir(out_dir, case_id) / RESULT_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("row"), dict) else None


def columns(rows: Sequence[Mapping[str, Any]], axes: Sequence[str]) -> list[str]:
    """Column order: index, case_id, the axes, status columns, then summary.*, metrics.*."""
    head = [*FIXED_COLUMNS, *axes, *STATUS_COLUMNS]
    if any("controlled" in r for r in rows):
        head.append("controlled")
    rest = sorted({k for r in rows for k in r} - set(head))

    def first(prefix: str) -> list[str]:
        return [c for c in rest if c.startswith(prefix)]

    kpis, base = first("kpis."), first("baseline.kpis.")
    summary = first("summary.")
    return (
        head
        + kpis
        + base
        + summary
        + [c for c in rest if c not in kpis and c not in base and c not in summary]
    )


def write_table(out_dir: Path, rows: Iterable[Mapping[str, Any]], axes: Sequence[str]) -> None:
    """``results.parquet`` and ``results.csv``, rows sorted by case index (atomic replace)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    ordered = sorted(rows, key=lambda r: int(r["index"]))
    cols = columns(ordered, axes)
    out_dir = Path(out_dir)
    table = pa.Table.from_pylist([{c: r.get(c) for c in cols} for r in ordered])
    tmp = out_dir / (TABLE_PARQUET + ".tmp")
    pq.write_table(table, tmp)
    tmp.replace(out_dir / TABLE_PARQUET)
    tmp = out_dir / (TABLE_CSV + ".tmp")
    with tmp.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        for r in ordered:
            writer.writerow({c: "" if r.get(c) is None else r.get(c) for c in cols})
    tmp.replace(out_dir / TABLE_CSV)


def write_manifest(out_dir: Path, manifest: Mapping[str, Any]) -> None:
    """``DIR/sweep.json``."""
    _write_json(Path(out_dir) / MANIFEST_FILE, manifest)


def read_manifest(out_dir: Path) -> dict[str, Any]:
    """``DIR/sweep.json`` (raises OSError / ValueError when missing or broken)."""
    data = json.loads((Path(out_dir) / MANIFEST_FILE).read_text(encoding="utf-8"))
    if not isinstance(data, dict) or "axes" not in data:
        raise ValueError(f"{Path(out_dir) / MANIFEST_FILE}: not a sweep manifest")
    return data


def read_table(out_dir: Path) -> list[dict[str, Any]]:
    """The rows of ``results.parquet`` (``results.csv`` when there is no Parquet file)."""
    out_dir = Path(out_dir)
    parquet = out_dir / TABLE_PARQUET
    if parquet.is_file():
        import pyarrow.parquet as pq

        return pq.read_table(parquet).to_pylist()
    with (out_dir / TABLE_CSV).open(newline="", encoding="utf-8") as fh:
        rows = []
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                row[k] = _from_csv(v)
            rows.append(row)
        return rows


def _from_csv(text: str) -> Any:
    if text == "":
        return None
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(text, text)

"""``drillstring-sim bench --compare OTHER``: this model against another checkout's, in one run.

On a shared machine the speed of the CPU moves by tens of percent within minutes (the host's
steal counter does not always show it), so two benchmark runs one after the other cannot tell
a 10 % change from noise. This benchmark builds both models in one process and steps them in
turns, a slice of output periods each (the order alternating), so that whatever the machine does
at any moment weighs on both alike. It reports each side's us/step and RTF over its own slices,
the ratio of the totals and the median and quartiles of the slice-by-slice ratios, and whether
the two produced the same outputs: every scalar of every output period, compared bit for bit and
as the largest deviation relative to each output's range.

``OTHER`` is a source tree of the package (a folder holding ``drillstring_sim/``, e.g.
``git worktree add /tmp/old <commit>``). Its package is copied, with its ``config/`` and
``package.xml``, under a per-user cache folder keyed by the digest of its sources and imported
as ``drillstring_sim_other``: its relative imports resolve within the copy and its configuration
is its own. Its numba kernels compile on the first comparison and are cached with the copy.

``--set-this KEY=VALUE`` applies an override to this side only: against a copy of the same tree
(``--compare .``) that is the cost of an option measured in one run, e.g.
``--set-this bit_rock.penetration.model=detournay`` (the outputs then differ, as they should).
"""

from __future__ import annotations

import hashlib
import importlib
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

OTHER_PACKAGE = "drillstring_sim_other"
# simulated seconds stepped by one side before the other takes its turn
SLICE_S = 0.25


def _tree_digest(package_dir: Path) -> str:
    """Digest of what the copy holds: the package's sources, the tree's config/ and
    package.xml (an edited tree is never compared through a stale copy)."""
    tree = package_dir.parent
    files = [*package_dir.rglob("*.py"), tree / "package.xml"]
    if (tree / "config").is_dir():
        files += [f for f in (tree / "config").rglob("*") if f.is_file()]
    h = hashlib.sha256()
    for path in sorted(f for f in files if f.is_file()):
        h.update(str(path.relative_to(tree)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def import_other(tree: str | Path, cache_root: Path | None = None) -> Any:
    """Import the package of the source tree ``tree`` under the name ``drillstring_sim_other``
    (a copy under ``cache_root``, default ``$XDG_CACHE_HOME/drillstring_sim/compare``); returns
    the module. ValueError if ``tree`` holds no ``drillstring_sim`` package."""
    tree = Path(tree).resolve()
    src = tree / "drillstring_sim"
    if not (src / "__init__.py").is_file() or not (src / "model").is_dir():
        raise ValueError(f"--compare {tree}: no drillstring_sim package in that folder")
    if cache_root is None:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        cache_root = Path(base) / "drillstring_sim" / "compare"
    root = cache_root / _tree_digest(src)
    dst = root / OTHER_PACKAGE
    if not dst.is_dir():
        tmp = root.with_name(root.name + f".tmp{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(src, tmp / OTHER_PACKAGE, ignore=shutil.ignore_patterns("__pycache__"))
        if (tree / "config").is_dir():
            shutil.copytree(tree / "config", tmp / "config")
        if (tree / "package.xml").is_file():
            shutil.copy2(tree / "package.xml", tmp / "package.xml")
        try:
            os.replace(tmp, root)
        except OSError:  # another process made it first
            shutil.rmtree(tmp, ignore_errors=True)
    if OTHER_PACKAGE in sys.modules:
        loaded = Path(sys.modules[OTHER_PACKAGE].__file__).resolve().parent
        if loaded != dst.resolve():  # another tree's (or copy's) before: forget it first
            _forget_other(loaded.parent)
    if str(root) not in sys.path:
        sys.path.append(str(root))  # last: the copy's folder shadows nothing
    importlib.invalidate_caches()
    return importlib.import_module(OTHER_PACKAGE)


def _forget_other(root: Path) -> None:
    """Drop the ``drillstring_sim_other`` package imported from the copy in ``root`` (its
    modules and its sys.path entry), so that another tree can be imported under that name in
    the same process; what still refers to the old modules keeps them."""
    for name in [m for m in sys.modules if m == OTHER_PACKAGE or m.startswith(OTHER_PACKAGE + ".")]:
        del sys.modules[name]
    sys.path[:] = [p for p in sys.path if Path(p).resolve() != root.resolve()]


def _build(package: str, overrides: list[str]) -> Any:
    config = importlib.import_module(f"{package}.config")
    model = importlib.import_module(f"{package}.model")
    return model.Simulator(config.load_config(None, overrides))


def _scalars(out: Any) -> dict[str, float]:
    return {k: float(v) for k, v in vars(out).items() if isinstance(v, (int, float))}


def run_compare(
    other_tree: str | Path,
    element_length_m: float = 10.0,
    dt_s: float = 0.001,
    duration_s: float = 10.0,
    warmup_s: float = 1.0,
    overrides: tuple[str, ...] = (),
    cache_root: Path | None = None,
    this_overrides: tuple[str, ...] = (),
) -> dict[str, Any]:
    """Step this package's model and ``other_tree``'s in alternating slices of ``SLICE_S``
    simulated seconds until each has stepped ``duration_s``; returns the figures.
    ``overrides`` go to both models, ``this_overrides`` to this one only."""
    import drillstring_sim

    import_other(other_tree, cache_root)
    opts = [
        f"numerics.element_length_m={element_length_m}",
        f"numerics.dt_s={dt_s}",
        f"numerics.output_period_s={max(dt_s, round(0.01 / dt_s) * dt_s)}",
        *overrides,
    ]
    sims = {
        "this": _build("drillstring_sim", [*opts, *this_overrides]),
        "other": _build(OTHER_PACKAGE, opts),
    }
    period_s = sims["this"].output_period_s
    if sims["other"].output_period_s != period_s or sims["other"].dt_s != sims["this"].dt_s:
        raise ValueError("the two models do not step the same periods")
    for sim in sims.values():
        for _ in range(max(1, round(warmup_s / period_s))):
            sim.advance()
    per_slice = max(1, round(SLICE_S / period_s))
    n_slices = max(2, round(duration_s / (per_slice * period_s)))
    wall = {k: [] for k in sims}
    outs: dict[str, list[dict[str, float]]] = {k: [] for k in sims}
    for i in range(n_slices):
        for name in ("this", "other") if i % 2 == 0 else ("other", "this"):
            sim, rows = sims[name], outs[name]
            t0 = time.perf_counter()
            for _ in range(per_slice):
                rows.append(_scalars(sim.advance()))
            wall[name].append(time.perf_counter() - t0)
    steps = n_slices * per_slice * sims["this"].steps_per_output
    sim_s = n_slices * per_slice * period_s
    # the outputs both versions have, by name (a newer version may add some)
    names = [k for k in outs["this"][0] if k in outs["other"][0]]
    a = np.array([[row[k] for k in names] for row in outs["this"]])
    b = np.array([[row[k] for k in names] for row in outs["other"]])
    # the range of each output over the run, the larger of the two sides' (an output that
    # stays constant on one side only, e.g. the ROP against --set-this penetration, is measured
    # against the range it has on the other)
    span = np.maximum(
        np.ptp(np.where(np.isfinite(b), b, 0.0), axis=0),
        np.ptp(np.where(np.isfinite(a), a, 0.0), axis=0),
    )
    span[span == 0.0] = 1.0
    diff = np.abs(a - b) / span
    diff[np.isnan(a) & np.isnan(b)] = 0.0
    worst = int(np.argmax(np.max(np.nan_to_num(diff, nan=np.inf), axis=0)))
    w_this, w_other = np.array(wall["this"]), np.array(wall["other"])
    ratios = w_other / w_this  # > 1: this one is faster
    return {
        "this": str(Path(drillstring_sim.__file__).resolve().parent.parent),
        "other": str(Path(other_tree).resolve()),
        "this_overrides": list(this_overrides),
        "dofs": sims["this"].info.dofs,
        "element_length_m": element_length_m,
        "dt_s": sims["this"].dt_s,
        "simulated_s_each": sim_s,
        "slices": n_slices,
        "this_step_us": 1e6 * float(w_this.sum()) / steps,
        "other_step_us": 1e6 * float(w_other.sum()) / steps,
        "this_real_time_factor": sim_s / float(w_this.sum()),
        "other_real_time_factor": sim_s / float(w_other.sum()),
        "speed_ratio": float(w_other.sum() / w_this.sum()),
        "speed_ratio_slices_median": float(np.median(ratios)),
        "speed_ratio_slices_q25": float(np.percentile(ratios, 25)),
        "speed_ratio_slices_q75": float(np.percentile(ratios, 75)),
        "outputs_compared": len(names),
        "outputs_only_this": [k for k in outs["this"][0] if k not in outs["other"][0]],
        "outputs_identical": bool(np.array_equal(a, b, equal_nan=True)),
        "outputs_max_deviation_of_range": float(np.max(diff)) if diff.size else 0.0,
        "outputs_max_deviation_name": names[worst] if names and np.max(diff) > 0 else "",
    }


def format_compare(res: dict[str, Any]) -> str:
    """The figures of :func:`run_compare` as lines of text."""
    return "\n".join(
        [
            f"this:  {res['this']}"
            + (f" with {' '.join(res['this_overrides'])}" if res.get("this_overrides") else ""),
            f"other: {res['other']}",
            f"{res['dofs']} DOFs, {res['element_length_m']:g} m elements, dt {res['dt_s']:g} s, "
            f"{res['simulated_s_each']:g} s simulated each in {res['slices']} alternating slices",
            f"this:  {res['this_step_us']:.1f} us/step, RTF {res['this_real_time_factor']:.2f}",
            f"other: {res['other_step_us']:.1f} us/step, RTF {res['other_real_time_factor']:.2f}",
            f"speed ratio this/other: {res['speed_ratio']:.3f} (slices: median "
            f"{res['speed_ratio_slices_median']:.3f}, quartiles "
            f"{res['speed_ratio_slices_q25']:.3f}-{res['speed_ratio_slices_q75']:.3f})",
            f"outputs identical: {res['outputs_identical']} ({res['outputs_compared']} "
            f"scalars per period compared; largest deviation "
            f"{res['outputs_max_deviation_of_range']:.3g} of its range"
            + (
                f", {res['outputs_max_deviation_name']})"
                if res["outputs_max_deviation_name"]
                else ")"
            ),
        ]
        + (
            [f"only in this version: {', '.join(res['outputs_only_this'])}"]
            if res["outputs_only_this"]
            else []
        )
    )

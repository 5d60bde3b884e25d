"""``drillstring-sim run``: an offline run as fast as the model goes, recorded as a bag.

The run advances ``Simulator(cfg)`` one output period at a time up to the duration (default
``numerics.record_length_s``) and writes into the output folder:

- ``bag/`` - a rosbag2-layout MCAP bag with the same topic names, types and QoS as the live node
  (see :mod:`drillstring_sim.topics`): every scalar output and ``sim/applied_inputs`` each output
  period, ``seawater/lateral_profile`` at 10 Hz (unless ``--no-profile``), ``/diagnostics`` at
  1 Hz, and the applied inputs on the input topics, so that the bag can drive a replay. Log time
  is simulation time in ns. ``/clock`` is not recorded: the log time is the clock, and
  ``ros2 bag play --clock`` publishes it.
- ``summary.json`` - figures of the record (WOB statistics and spectral peaks, stick fraction,
  bounce / reverse-rotation events, stroke, top displacement and mid-seawater lateral range).

The bag is written incrementally (chunks of 1 s) and closed also on Ctrl-C (exit code 130) and
on a :class:`~drillstring_sim.model.SolverError` (one line on stderr, exit code 1); a bad
configuration exits with code 2 and the :class:`~drillstring_sim.config.ConfigError` message.

:func:`simulate` is the one loop that builds a simulator from a configuration, advances it one
output period at a time and returns the record (:class:`SimulationRun`); ``run`` writes its bag
from it, and ``validate``, the sweep cases and ``bench --accuracy`` reduce its record to metrics.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import json
import math
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from drillstring_sim import __version__
from drillstring_sim.bag import BagError, BagWriter

# For the annotations only: the model, the analysis record and the topics (ROS message types)
# are imported where they are used, so that simulate() needs no ROS (the sweep's workers).
if TYPE_CHECKING:
    from drillstring_sim.analysis.loader import OutputCollector, Record
    from drillstring_sim.config import SimConfig
    from drillstring_sim.model import ModelInfo, StepOutputs
    from drillstring_sim.topics import TopicSpec

BAG_SUBFOLDER = "bag"
SUMMARY_FILENAME = "summary.json"
WOB_PEAK_COUNT = 5

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class RunError(ValueError):
    """A run cannot start: bad duration or output folder."""


def _model_api() -> tuple[Callable[[Any], Any], tuple[type[Exception], ...]]:
    """``Simulator`` and the model's failure types (imported when a run starts).

    ``SolverError`` (time stepping) and ``StaticSolveError`` (the initial static equilibrium)
    both end a run with exit code 1 and one line on stderr.
    """
    from drillstring_sim import model

    errors: list[type[Exception]] = [model.SolverError]
    static_error = getattr(model, "StaticSolveError", None)
    if isinstance(static_error, type) and issubclass(static_error, Exception):
        errors.append(static_error)
    return model.Simulator, tuple(errors)


def _step_inputs(fields: Mapping[str, float] | None) -> Any:
    """``StepInputs`` of the given fields (None: None, the embedded motion)."""
    if fields is None:
        return None
    from drillstring_sim.model import StepInputs

    return StepInputs(**fields)


# -- record statistics ---------------------------------------------------------------------------
@dataclass
class _Record:
    """The scalar series the summary needs, one sample per output period."""

    t_s: list[float] = field(default_factory=list)
    wob_n: list[float] = field(default_factory=list)
    bit_speed_rad_s: list[float] = field(default_factory=list)
    stick: list[bool] = field(default_factory=list)
    bounce: list[bool] = field(default_factory=list)
    reverse: list[bool] = field(default_factory=list)
    stroke_m: list[float] = field(default_factory=list)
    top_displacement_m: list[float] = field(default_factory=list)
    mid_u_m: list[float] = field(default_factory=list)
    mid_v_m: list[float] = field(default_factory=list)
    rop_m_s: list[float] = field(default_factory=list)
    hole_depth_m: list[float] = field(default_factory=list)
    newton_max: int = 0

    def add(self, out: Any) -> None:
        self.t_s.append(float(out.t_s))
        self.wob_n.append(float(out.wob_n))
        self.bit_speed_rad_s.append(float(out.bit_speed_rad_s))
        self.stick.append(bool(out.stick))
        self.bounce.append(bool(out.bounce))
        self.reverse.append(bool(out.reverse))
        self.stroke_m.append(float(out.stroke_m))
        self.top_displacement_m.append(float(out.top_displacement_m))
        self.mid_u_m.append(float(out.mid_seawater_u_m))
        self.mid_v_m.append(float(out.mid_seawater_v_m))
        self.rop_m_s.append(float(out.rop_m_s))
        self.hole_depth_m.append(float(out.hole_depth_m))
        self.newton_max = max(self.newton_max, int(out.newton_iterations_max))

    def __len__(self) -> int:
        return len(self.t_s)


def _stats(values: Sequence[float], keys: tuple[str, ...] = ("mean", "min", "max")) -> dict:
    if not values:
        return {k: None for k in keys}
    arr = np.asarray(values, dtype=float)
    funcs = {"mean": np.mean, "min": np.min, "max": np.max}
    return {k: float(funcs[k](arr)) for k in keys}


def count_entries(flags: Sequence[bool]) -> int:
    """Number of entries into a state: rising edges, counting a record that starts in it."""
    if not flags:
        return 0
    arr = np.asarray(flags, dtype=bool)
    return int(arr[0]) + int(np.count_nonzero(arr[1:] & ~arr[:-1]))


def wob_peaks(wob_n: Sequence[float], dt_s: float, n: int = WOB_PEAK_COUNT) -> list[dict]:
    """The ``n`` largest peaks of the WOB single-sided amplitude spectrum, DC excluded."""
    from drillstring_sim.analysis.spectrum import amplitude_spectrum, spectral_peaks

    if len(wob_n) < 2:
        return []
    freq, amp = amplitude_spectrum(np.asarray(wob_n, dtype=float), dt_s)
    peaks = spectral_peaks(freq, amp, n=n, exclude_dc=True)
    return [{"freq_hz": float(p["freq_hz"]), "amp_n": float(p["amp"])} for p in peaks]


def summarize(rec: _Record, *, period_s: float) -> dict[str, Any]:
    """The record part of ``summary.json``."""
    return {
        "wob_n": _stats(rec.wob_n),
        "wob_peaks": wob_peaks(rec.wob_n, period_s),
        "bit_speed_rad_s": _stats(rec.bit_speed_rad_s),
        "stick_fraction": float(np.mean(rec.stick)) if rec.stick else None,
        "bit_bounce_events": count_entries(rec.bounce),
        # the model flags reverse from the sign of the bit speed, which during stick is
        # round-off (|speed| ~ 1e-21 rad/s): only a slipping bit really rotates backwards
        "reverse_rotation_events": count_entries(
            [r and not s for r, s in zip(rec.reverse, rec.stick, strict=True)]
        ),
        "stroke_m": _stats(rec.stroke_m, ("min", "max")),
        "top_displacement_m": _stats(rec.top_displacement_m, ("min", "max")),
        "lateral_mid_seawater_m": _stats(rec.mid_u_m, ("min", "max")),
        "lateral_mid_seawater_v_m": _stats(rec.mid_v_m, ("min", "max")),
        "rop_m_s": _stats(rec.rop_m_s),
        "hole_depth_m": _stats(rec.hole_depth_m, ("min", "max")),
        "newton_iterations_max": rec.newton_max,
    }


CONVENTIONS = {
    "top_displacement_m": "model frame, z down: positive = downward (the bag topic "
    "top/displacement is up positive)",
    "stroke_m": "compensator stroke, z down (as the topic compensator/stroke)",
    "lateral_mid_seawater_m": "model x displacement u at mid seawater depth (= REP-103 x)",
    "lateral_mid_seawater_v_m": "model y displacement v at mid seawater depth (REP-103 y = -v)",
    "wob_peaks": "single-sided amplitude spectrum of the whole WOB record, rectangular window, "
    "DC excluded, largest first",
    "real_time_factor": "simulated seconds per wall-clock second of stepping",
    "reverse_rotation_events": "entries into reverse rotation (bit speed < 0) while not in stick",
    "bit_bounce_events": "entries into bounce (WOB == 0)",
    "rop_m_s": "rate of penetration (the topic drilling/rop): hole deepened per second",
    "hole_depth_m": "measured depth of the rock surface under the bit (drilling/hole_depth)",
}


# -- the run -------------------------------------------------------------------------------------
class StopRequest:
    """SIGINT / SIGTERM handling of a run: stop between two output periods, bag finalised.

    While the stepping loop runs (``armed``) the first signal only sets ``requested``, so the
    period in progress is completed and recorded whole; a second signal, or one outside the
    loop (building the simulator), raises :class:`KeyboardInterrupt` at once.
    """

    def __init__(self) -> None:
        self.requested = threading.Event()
        self.armed = False
        self.reason = ""

    def handle(self, signum: int, _frame: Any) -> None:
        """Signal handler."""
        name = signal.Signals(signum).name
        if self.armed and not self.requested.is_set():
            self.reason = name
            self.requested.set()
            return
        raise KeyboardInterrupt(name)

    def install(self) -> dict[int, Any]:
        """Install for SIGINT and SIGTERM (main thread only); returns the previous handlers."""
        if threading.current_thread() is not threading.main_thread():
            return {}
        return {sig: signal.signal(sig, self.handle) for sig in (signal.SIGINT, signal.SIGTERM)}


# -- the one model run ---------------------------------------------------------------------------
@dataclass
class SimulationRun:
    """What :func:`simulate` returns: the model's figures, the record and how the run ended.

    ``error`` is the model's failure that ended the run (``SolverError`` while stepping, or
    ``SolverError`` / ``StaticSolveError`` while building, then ``info`` is None and nothing
    was stepped); ``interrupted`` the reason a stop request or a ``KeyboardInterrupt`` ended it
    (only with a ``stop``). The outputs up to the end are in the record either way (with
    ``collect``) and in the summary statistics.
    """

    info: ModelInfo | None
    period_s: float  # output period: the simulator's (the configuration's if the build failed)
    n_outputs: int = 0
    build_s: float = 0.0
    wall_s: float = 0.0  # stepping, after the untimed outputs: wall clock ...
    cpu_s: float = 0.0  # ... and this process's CPU time
    error: BaseException | None = None
    interrupted: str = ""
    series: _Record = field(default_factory=_Record)  # what the summary statistics are made of
    collector: OutputCollector | None = None  # with ``collect``: the analysis record

    @property
    def completed(self) -> bool:
        """Every requested output period was stepped."""
        return self.info is not None and self.error is None and not self.interrupted

    @property
    def duration_s(self) -> float:
        """Simulated seconds stepped (whole output periods)."""
        return self.n_outputs * self.period_s

    def record(self, meta: dict[str, Any] | None = None) -> Record:
        """The outputs as an analysis :class:`~drillstring_sim.analysis.loader.Record` (for
        the metrics and figures); ``RecordError`` with fewer than two outputs, ValueError when
        the run did not collect them."""
        if self.collector is None:
            raise ValueError("simulate(collect=False) keeps no record")
        return self.collector.record(meta)

    def summary(self, **figures: Any) -> dict[str, Any]:
        """The run's part of ``summary.json``: the model's size and static operating point, the
        build and stepping times, how the run ended, ``figures`` (e.g. the bag's message count)
        and the record statistics of :func:`summarize`."""
        if self.info is None:
            return {"completed": False, "error": f"{type(self.error).__name__}: {self.error}"}
        info = self.info
        out: dict[str, Any] = {
            "dt_s": float(info.dt_s),
            "output_period_s": self.period_s,
            "dofs": int(info.dofs),
            "n_elements": int(info.n_elements),
            "hook_load_static_n": float(info.hook_load_static_n),
            "bit_position_static_m": float(info.bit_position_static_m),
            "build_s": self.build_s,
        }
        if self.error is not None:
            out["error"] = f"{type(self.error).__name__}: {self.error}"
        elif self.interrupted:
            out["error"] = f"interrupted ({self.interrupted})"
        out.update(
            completed=self.completed,
            duration_s=self.duration_s,
            n_outputs=self.n_outputs,
            wall_s=self.wall_s,
            real_time_factor=self.duration_s / self.wall_s if self.wall_s > 0 else None,
        )
        out.update(figures)
        out.update(summarize(self.series, period_s=self.period_s))
        return out


def simulate(
    cfg: SimConfig,
    duration_s: float | None = None,
    *,
    collect: bool = True,
    profile_every: int | None = None,
    on_start: Callable[[ModelInfo], None] | None = None,
    on_output: Callable[[int, StepOutputs], None] | None = None,
    stop: StopRequest | None = None,
    untimed_outputs: int = 0,
    inputs: Callable[[int], Mapping[str, float] | None] | None = None,
) -> SimulationRun:
    """Build ``Simulator(cfg)``, advance it to ``duration_s`` and return the run with its record.

    The one model run of the package: ``run`` (:func:`run_simulation`, which writes the bag from
    ``on_output``), ``validate``, the sweep cases and ``bench --accuracy`` all step the model
    through it. The simulator is advanced ``round(duration_s / numerics.output_period_s)``
    output periods (``duration_s`` None: ``numerics.record_length_s``) with the configuration's
    embedded inputs (``advance()``).

    - ``collect``: keep the outputs for :meth:`SimulationRun.record` (the lateral profile every
      ``profile_every`` outputs, default every 0.1 s); the summary statistics are kept always;
    - ``on_start(info)``: called once the simulator is built, before the first period (not
      when the build failed); ``on_output(k, out)``: after each output period ``k`` (from 0),
      before the output is added to the record. An exception from either ends the run and
      propagates, as does any exception that is not the model's failure;
    - ``stop``: armed while stepping; a request ends the run between two output periods, and a
      ``KeyboardInterrupt`` while stepping ends it as interrupted instead of propagating;
    - ``untimed_outputs``: the first output periods are stepped before ``wall_s`` and ``cpu_s``
      start (e.g. one, which also compiles what the build left to compile);
    - ``inputs(k)``: the controller inputs of output period ``k``, a mapping of
      :class:`~drillstring_sim.model.StepInputs` fields (the latest value of each input, as
      the node passes them; the fields left out, or a None mapping, follow the embedded
      motion), given to ``advance(StepInputs(...))``; None: ``advance()`` every period.

    The model's failures (``SolverError``, ``StaticSolveError``) do not raise: they end the run
    and are its ``error``. ValueError for a negative or non-finite ``duration_s``.
    """
    simulator_cls, solver_errors = _model_api()
    config_period = float(cfg.numerics.output_period_s)
    total = float(cfg.numerics.record_length_s if duration_s is None else duration_s)
    if not (math.isfinite(total) and total >= 0.0):
        raise ValueError(f"duration {total!r} s must be a finite number >= 0")
    n_periods = round(total / config_period)
    t_build = time.perf_counter()
    try:
        sim = simulator_cls(cfg)
    except solver_errors as exc:
        return SimulationRun(None, config_period, error=exc)
    info = sim.info
    run = SimulationRun(info, float(info.output_period_s), build_s=time.perf_counter() - t_build)
    if collect:
        from drillstring_sim.analysis.loader import OutputCollector

        every = max(1, round(0.1 / config_period)) if profile_every is None else profile_every
        run.collector = OutputCollector(profile_every=every)
    if on_start is not None:
        on_start(info)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    try:
        if stop is not None:
            stop.armed = True
        for k in range(n_periods):
            if stop is not None and stop.requested.is_set():
                raise KeyboardInterrupt(stop.reason)
            out = sim.advance(None if inputs is None else _step_inputs(inputs(k)))
            if on_output is not None:
                on_output(k, out)
            run.series.add(out)
            if run.collector is not None:
                run.collector.add(out)
            run.n_outputs = k + 1
            if run.n_outputs == untimed_outputs:
                wall0, cpu0 = time.perf_counter(), time.process_time()
    except solver_errors as exc:
        run.error = exc
    except KeyboardInterrupt as exc:
        if stop is None:
            raise
        run.interrupted = str(exc) or "KeyboardInterrupt"
    finally:
        if stop is not None:
            stop.armed = False
        run.wall_s = time.perf_counter() - wall0
        run.cpu_s = time.process_time() - cpu0
    return run


@dataclass
class RunResult:
    """Outcome of :func:`run_simulation`."""

    exit_code: int
    out_dir: Path
    summary: dict[str, Any]
    message: str = ""


def default_out_dir(config_path: str | None, now: _dt.datetime | None = None) -> Path:
    """``runs/<config stem>-<YYYYmmdd-HHMMSS>`` (a ``-N`` suffix when that exists)."""
    stem = Path(config_path).stem if config_path else "default"
    stamp = (now or _dt.datetime.now()).strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{stem}-{stamp}"
    candidate, i = base, 1
    while candidate.exists():
        candidate = base.with_name(f"{base.name}-{i}")
        i += 1
    return candidate


def _bag_topics(include_profile: bool) -> list[TopicSpec]:
    from drillstring_sim import topics

    specs = []
    for spec in topics.TOPICS:
        if spec.name == "/clock":
            continue
        if spec.name == "seawater/lateral_profile" and not include_profile:
            continue
        specs.append(spec)
    return specs


def _every(rate_hz: float, period_s: float) -> int:
    """Output periods between two samples of a topic published at ``rate_hz``."""
    return max(1, round(1.0 / (rate_hz * period_s)))


def run_simulation(
    cfg: Any,
    *,
    out_dir: Path,
    duration_s: float | None = None,
    include_profile: bool = True,
    config_path: str | None = None,
    overrides: Sequence[str] = (),
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    stop: StopRequest | None = None,
) -> RunResult:
    """Run the model to ``duration_s`` and write the bag and ``summary.json`` into ``out_dir``.

    Returns the exit code (0 done, 1 solver failure, 130 interrupted) with the summary; the bag
    and the summary are written in every case once the simulator is built. ``stop`` (set by the
    signal handlers of the command line) ends the run cleanly between two output periods. Raises
    :class:`RunError` for a duration that is not a positive multiple of the output period, or
    an output folder that already holds a run.
    """
    from rclpy.serialization import serialize_message
    from tqdm import tqdm

    from drillstring_sim import topics

    emit = log or (lambda line: print(line, file=sys.stderr))
    requested = float(cfg.numerics.record_length_s if duration_s is None else duration_s)
    period = float(cfg.numerics.output_period_s)
    if not (math.isfinite(requested) and requested > 0.0):
        raise RunError(f"--duration {requested!r} s must be a positive finite number")
    n_periods = round(requested / period)
    if n_periods < 1:
        raise RunError(
            f"--duration {requested:g} s is shorter than one output period ({period:g} s)"
        )
    out_dir = Path(out_dir)
    bag_dir = out_dir / BAG_SUBFOLDER
    if bag_dir.exists() or (out_dir / SUMMARY_FILENAME).exists():
        raise RunError(f"output folder {str(out_dir)!r} already holds a run: choose another")

    summary: dict[str, Any] = {
        "version": f"drillstring_sim {__version__}",
        "config": str(config_path) if config_path else "default",
        "overrides": list(overrides),
        "requested_duration_s": requested,
        "output_period_s": period,
        "include_profile": include_profile,
        "bag": BAG_SUBFOLDER,
    }
    with contextlib.ExitStack() as stack:
        writer: BagWriter | None = None
        names: dict[str, str] = {}
        bar: Any = None
        t0 = last_post = 0.0
        k_post = 0
        # the profile at t = 0.1 s, 0.2 s, ... and /diagnostics at t = 1 s, 2 s, ... (whole
        # periods of the simulator's output period)
        profile_every = diag_every = 1

        def open_bag(info: ModelInfo) -> None:
            nonlocal writer, bar, t0, last_post, period, profile_every, diag_every
            period = float(info.output_period_s)
            profile_every = _every(topics.PROFILE_RATE_HZ, period)
            diag_every = _every(topics.DIAGNOSTICS_RATE_HZ, period)
            bar = tqdm(
                total=round(n_periods * period, 6),
                unit="s",
                unit_scale=False,
                desc="sim time",
                file=sys.stderr,
                disable=not progress,
                leave=False,
                bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s sim "
                "[{elapsed}<{remaining}{postfix}]",
            )
            stack.callback(bar.close)
            writer = stack.enter_context(BagWriter(bag_dir, storage_name=BAG_SUBFOLDER))
            for spec in _bag_topics(include_profile):
                names[spec.name] = spec.resolved("/")
                writer.add_topic(names[spec.name], spec.msg_type, spec.qos.rosbag2_yaml())
            t0 = last_post = time.perf_counter()

        def record(k: int, out: StepOutputs) -> None:
            nonlocal last_post, k_post
            t_ns = topics.time_ns(out.t_s)
            messages = topics.outputs_to_messages(
                out, include_profile=include_profile and (k + 1) % profile_every == 0
            )
            messages += topics.applied_inputs_to_messages(out)
            if (k + 1) % diag_every == 0:
                elapsed = time.perf_counter() - t0
                rtf = (k + 1) * period / elapsed if elapsed > 0 else None
                messages.append(
                    ("/diagnostics", topics.diagnostics_message(out, real_time_factor=rtf))
                )
            for name, msg in messages:
                writer.write(names[name], t_ns, serialize_message(msg))
            bar.update(period)
            now = time.perf_counter()
            if now - last_post >= 0.5:  # real-time factor over the last half second
                bar.set_postfix_str(f"RTF {(k + 1 - k_post) * period / (now - last_post):.2f}")
                last_post, k_post = now, k + 1

        run = simulate(
            cfg,
            requested,
            collect=False,
            on_start=open_bag,
            on_output=record,
            stop=stop or StopRequest(),
        )
    if run.info is None:  # the build failed: no bag
        summary.update(run.summary())
        _write_summary(out_dir, summary)
        return RunResult(EXIT_FAILED, out_dir, summary, f"solver failed: {run.error}")
    exit_code, message = EXIT_OK, ""
    if run.error is not None:
        exit_code, message = EXIT_FAILED, f"solver failed: {run.error}"
    elif run.interrupted:
        exit_code = EXIT_INTERRUPTED
        message = f"interrupted ({run.interrupted}) at t = {run.duration_s:g} s: bag closed"
    messages = writer.message_count if writer is not None else 0
    summary.update(run.summary(messages=messages))
    summary["conventions"] = CONVENTIONS
    _write_summary(out_dir, summary)
    if exit_code == EXIT_OK:
        emit(
            f"{out_dir}: {run.duration_s:g} s simulated in {run.wall_s:.1f} s "
            f"(RTF {summary['real_time_factor']:.2f}), {messages} messages"
        )
    return RunResult(exit_code, out_dir, summary, message)


def _num(x: Any, fmt: str, scale: float = 1.0) -> str:
    """A summary figure for a person: formatted, or "n/a" when missing or not finite."""
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        return "n/a"
    return format(x * scale, fmt)


def _num_or_none(x: Any) -> float:
    """A summary number as a float (nan when missing)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return float("nan")
    return float(x)


def headline(summary: dict[str, Any], out_dir: Path) -> list[str]:
    """The run's headline figures, as ``run`` prints them (all of them in summary.json):
    the model, the WOB and its largest spectral peak, the bit speed and stick-slip, the
    drilling (when the hole deepened: ROP in m/h, the hole depth), the events, the
    compensator stroke, the string's top and mid-seawater lateral range."""
    wob = summary.get("wob_n") or {}
    bit = summary.get("bit_speed_rad_s") or {}
    stroke = summary.get("stroke_m") or {}
    top = summary.get("top_displacement_m") or {}
    lat = summary.get("lateral_mid_seawater_m") or {}
    peaks = summary.get("wob_peaks") or []
    stick = summary.get("stick_fraction")
    rop = summary.get("rop_m_s") or {}
    hole = summary.get("hole_depth_m") or {}
    drilled = _num_or_none(hole.get("max")) - _num_or_none(hole.get("min"))
    lines = [
        f"  model       {summary.get('n_elements')} elements, {summary.get('dofs')} DOF, dt "
        f"{_num(summary.get('dt_s'), '.3g', 1e3)} ms; static hook load "
        f"{_num(summary.get('hook_load_static_n'), '.1f', 1e-3)} kN",
        f"  WOB         mean {_num(wob.get('mean'), '.1f', 1e-3)} kN, "
        f"{_num(wob.get('min'), '.1f', 1e-3)} .. {_num(wob.get('max'), '.1f', 1e-3)} kN"
        + (
            f"; largest spectral peak {_num(peaks[0].get('freq_hz'), '.3f')} Hz, "
            f"{_num(peaks[0].get('amp_n'), '.2f', 1e-3)} kN"
            if peaks
            else ""
        ),
        f"  bit speed   mean {_num(bit.get('mean'), '.2f')} rad/s, "
        f"{_num(bit.get('min'), '.2f')} .. {_num(bit.get('max'), '.2f')} rad/s; in stick "
        f"{_num(stick, '.1f', 100.0)} % of the time",
        *(
            [
                f"  drilling    ROP mean {_num(rop.get('mean'), '.2f', 3600.0)} m/h, max "
                f"{_num(rop.get('max'), '.2f', 3600.0)} m/h; hole depth "
                f"{_num(hole.get('min'), '.2f')} .. {_num(hole.get('max'), '.2f')} m"
            ]
            if drilled > 0.0
            else []
        ),
        f"  events      {summary.get('bit_bounce_events', 'n/a')} bit bounce, "
        f"{summary.get('reverse_rotation_events', 'n/a')} reverse rotation; Newton iterations "
        f"at most {summary.get('newton_iterations_max', 'n/a')}",
        f"  stroke      {_num(stroke.get('min'), '.3f')} .. {_num(stroke.get('max'), '.3f')} m, "
        f"string top {_num(top.get('min'), '.3f')} .. {_num(top.get('max'), '.3f')} m "
        "(down positive)",
        f"  lateral     {_num(lat.get('min'), '.2f')} .. {_num(lat.get('max'), '.2f')} m at mid "
        "seawater depth",
        f"  results     {out_dir / SUMMARY_FILENAME}; bag {out_dir / BAG_SUBFOLDER} "
        f"(figures: drillstring-sim analyze {out_dir / BAG_SUBFOLDER})",
    ]
    return lines


def _write_summary(out_dir: Path, summary: dict[str, Any]) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / SUMMARY_FILENAME
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=True) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path


# -- command line --------------------------------------------------------------------------------
def _run_command(args: argparse.Namespace) -> int:
    from drillstring_sim.config import ConfigError, load_config

    config_path: str | None = args.config
    if config_path == "default" and not Path(config_path).exists():
        config_path = None
    overrides = list(args.set or [])
    try:
        cfg = load_config(config_path, overrides)
    except ConfigError as exc:
        print(f"drillstring-sim run: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:
        print(f"drillstring-sim run: cannot read config {args.config!r}: {exc}", file=sys.stderr)
        return EXIT_USAGE
    out_dir = Path(args.out) if args.out else default_out_dir(config_path)
    stop = StopRequest()
    previous = stop.install()
    try:
        result = run_simulation(
            cfg,
            out_dir=out_dir,
            duration_s=args.duration,
            include_profile=not args.no_profile,
            config_path=config_path,
            overrides=overrides,
            progress=not args.no_progress,
            stop=stop,
        )
    except RunError as exc:
        print(f"drillstring-sim run: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except (BagError, OSError) as exc:  # the output folder cannot be written
        print(f"drillstring-sim run: cannot write into {str(out_dir)!r}: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:  # while building the simulator: nothing written yet
        print("drillstring-sim run: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if result.message:
        print(f"drillstring-sim run: {result.message}", file=sys.stderr)
    if result.exit_code == EXIT_OK:
        print("\n".join(headline(result.summary, result.out_dir)), flush=True)
    return result.exit_code


def register(subparsers: Any) -> None:
    """Add the ``run`` command."""
    parser = subparsers.add_parser(
        "run",
        help="offline run as fast as possible: bag + summary.json",
        description="Run the simulator offline to the duration and record every output topic "
        "into DIR/bag (rosbag2 MCAP) with DIR/summary.json.",
    )
    parser.add_argument(
        "config", metavar="CONFIG", help="configuration YAML ('default': the shipped default)"
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="simulated seconds (default: numerics.record_length_s)",
    )
    parser.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="output folder (default: runs/<config stem>-<timestamp>)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key, e.g. numerics.element_length_m=50 (repeatable)",
    )
    parser.add_argument(
        "--no-profile", action="store_true", help="do not record seawater/lateral_profile"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    parser.set_defaults(func=_run_command)


def main(argv: list[str] | None = None) -> int:
    """``python -m drillstring_sim.runner CONFIG ...`` (same as ``drillstring-sim run``)."""
    top = argparse.ArgumentParser(prog="drillstring-sim")
    sub = top.add_subparsers(dest="command")
    register(sub)
    args = top.parse_args(["run", *(sys.argv[1:] if argv is None else argv)])
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())

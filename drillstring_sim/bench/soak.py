"""``drillstring-sim soak``: run the live node for a long time under a controller-like load and
check that it neither grows nor loses messages.

:func:`run_soak` starts ``sim_node`` (real time, recording) as a subprocess on a private DDS
domain restricted to localhost, and in this process

- publishes on every input topic (platform heave and drift, rotary speed and compensator force
  commands) at ``input_rate_hz``, slowly varying values as a controller would send;
- subscribes to every output topic and to /diagnostics (real-time factor, overruns);
- samples the node's resident memory (VmRSS) every ``sample_period_s``.

After ``duration_s`` it stops the node with SIGINT and compares the bag with what was published
and received. Memory growth is the least-squares slope of RSS after ``warmup_s`` (MiB per hour);
the targets are a growth below ``MAX_GROWTH_MIB_PER_H`` and no input message lost between its
publication and the bag (the node records every input message it receives, and every output it
publishes; the periods on all output topics must agree).

Every input value published is kept and matched, in order, with the bag's messages of its topic,
so that a loss is located: the report gives the publication times of the lost messages and the
host's UDP receive-buffer drops during the run (a best-effort input dropped by the kernel
never reaches the node). Publishing begins once every input publisher has matched the node's
subscription; a message published before the node's reader has matched the soak's writer
(discovery is two-sided) is not delivered by DDS and is reported apart, not as lost, when it
comes before the first delivered message of its topic and within ``MATCH_GRACE_S``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from array import array
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drillstring_sim.bag.mcapfile import ChunkTable

MAX_GROWTH_MIB_PER_H = 1e6 / 2**20  # the 1 MB per hour, in MiB
CHUNK_TABLE_BYTES = 8 * ChunkTable.FIELDS  # what the recorder keeps in memory per written chunk
SOAK_DOMAINS = tuple(range(215, 233))
PERIOD_TOPICS = ("/wob", "/bit/speed", "/sim/step_inputs", "/sim/applied_inputs")
# losses before the first delivered message of a topic and within this long after the first
# publication: the node's reader had not matched the soak's writer yet (see the module docstring)
MATCH_GRACE_S = 10.0
LOST_TIMES_KEPT = 200  # publication times of lost messages kept per topic in the report
KEY_FIELDS = {"/platform/drift": "x"}  # the field that identifies a published input (else data)


def udp_receive_buffer_errors() -> int | None:
    """The host's count of UDP datagrams dropped for a full socket receive buffer
    (``RcvbufErrors`` in /proc/net/snmp; None where it cannot be read)."""
    try:
        lines = [
            line.split()
            for line in Path("/proc/net/snmp").read_text().splitlines()
            if line.startswith("Udp:")
        ]
        return int(lines[1][lines[0].index("RcvbufErrors")])
    except (OSError, ValueError, IndexError):
        return None


def locate_losses(
    sent: list[tuple[float, float]], recorded: list[float] | np.ndarray
) -> tuple[list[float], int]:
    """Match published ``(t_s, value)`` in order with the recorded values of one topic.

    Returns the publication times of the messages not in the bag, and how many more came
    before the first delivered message and within ``MATCH_GRACE_S`` of the first publication
    (not delivered before the reader matched: see the module docstring; not in the returned
    times). Values are compared exactly (CDR keeps a float64 bit for bit).
    """
    rec = list(recorded)
    j = 0
    missing: list[float] = []
    first_delivered = math.inf
    for t_s, value in sent:
        if j < len(rec) and rec[j] == value:
            j += 1
            first_delivered = min(first_delivered, t_s)
        else:
            missing.append(t_s)
    if not sent:
        return [], 0
    limit = min(first_delivered, sent[0][0] + MATCH_GRACE_S)
    return [t for t in missing if t >= limit], sum(1 for t in missing if t < limit)


class SoakError(RuntimeError):
    """The node did not start, or died during the soak."""


def rss_bytes(pid: int) -> int:
    """Resident set size of a process (bytes) from /proc/<pid>/status."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise SoakError(f"no VmRSS for process {pid}")


@dataclass
class SoakReport:
    """Figures of one soak run."""

    duration_s: float
    warmup_s: float
    exit_code: int | None
    rss_warmup_mib: float
    rss_end_mib: float
    rss_growth_mib_per_h: float  # least-squares slope after the warm-up
    rss_samples: list[tuple[float, float]] = field(default_factory=list)  # (t s, MiB)
    rss_max_mib: float = math.nan
    # least-squares slope over the second half of the samples after the warm-up: about the
    # whole slope for a steady leak, well below it for a growth that levels off
    rss_growth_late_mib_per_h: float = math.nan
    bag_chunks: int = 0
    real_time_factor_min: float = math.nan
    real_time_factor_mean: float = math.nan
    overruns_total: int = 0
    lag_max_s: float = 0.0
    published: dict[str, int] = field(default_factory=dict)  # inputs we sent
    received: dict[str, int] = field(default_factory=dict)  # outputs we got
    in_bag: dict[str, int] = field(default_factory=dict)
    # from matching every published value with the bag (locate_losses); empty when not done
    inputs_lost_matched: dict[str, int] = field(default_factory=dict)
    inputs_lost_at_s: dict[str, list[float]] = field(default_factory=dict)  # first few
    inputs_before_match: dict[str, int] = field(default_factory=dict)
    udp_rcvbuf_drops: int | None = None  # the host's, during the run
    bag: str = ""
    bag_error: str = ""

    @property
    def index_growth_mib_per_h(self) -> float:
        """Memory the recorder keeps per written chunk (its chunk table, for the MCAP summary
        written at close), per hour: inherent in MCAP, grows with the bag's length, part of
        the RSS growth but not a leak."""
        if not self.bag_chunks or not self.duration_s > 0:
            return math.nan
        return self.bag_chunks * CHUNK_TABLE_BYTES / 2**20 / (self.duration_s / 3600.0)

    @property
    def inputs_lost(self) -> dict[str, int]:
        """Input messages published but not in the bag, per topic (from matching the values
        when that was done, else from the counts)."""
        if self.inputs_lost_matched:
            return dict(self.inputs_lost_matched)
        return {t: n - self.in_bag.get(t, 0) for t, n in self.published.items()}

    @property
    def periods_consistent(self) -> bool:
        """Every per-period output topic holds the same number of messages in the bag."""
        counts = {self.in_bag.get(t, -1) for t in PERIOD_TOPICS}
        return len(counts) == 1 and min(counts) > 0

    @property
    def outputs_missing_from_bag(self) -> dict[str, int]:
        """Outputs received by the subscriber beyond what the bag holds (must be none)."""
        return {
            t: n - self.in_bag.get(t, 0)
            for t, n in self.received.items()
            if n > self.in_bag.get(t, 0)
        }

    @property
    def records_ok(self) -> bool:
        """No message lost, clean exit, readable and consistent bag."""
        return (
            self.exit_code == 0
            and not self.bag_error
            and not any(self.inputs_lost.values())
            and not self.outputs_missing_from_bag
            and self.periods_consistent
        )

    @property
    def memory_ok(self) -> bool:
        """Memory growth after the warm-up below the target."""
        return self.rss_growth_mib_per_h < MAX_GROWTH_MIB_PER_H

    @property
    def ok(self) -> bool:
        """Targets met: memory growth, no message lost, clean exit, readable bag."""
        return self.records_ok and self.memory_ok

    def format(self) -> str:
        """Report for the command line."""
        lost = sum(self.inputs_lost.values())
        lines = [
            f"soak: {self.duration_s:.0f} s, node exit code {self.exit_code}",
            f"  RSS at {self.warmup_s:.0f} s: {self.rss_warmup_mib:.1f} MiB, at the end: "
            f"{self.rss_end_mib:.1f} MiB, max {self.rss_max_mib:.1f} MiB; growth after warm-up "
            f"{self.rss_growth_mib_per_h:+.2f} MiB/h (target < {MAX_GROWTH_MIB_PER_H:.3f} MiB/h "
            f"= 1 MB/h), over the last half {self.rss_growth_late_mib_per_h:+.2f} MiB/h",
            f"  of which the recorder's chunk table (MCAP summary, {self.bag_chunks} chunks; "
            f"inherent, bounded by the bag's length): {self.index_growth_mib_per_h:+.3f} MiB/h",
            f"  real-time factor min {self.real_time_factor_min:.3f}, mean "
            f"{self.real_time_factor_mean:.3f}; overruns {self.overruns_total}; worst lag "
            f"{self.lag_max_s * 1e3:.1f} ms",
            f"  inputs published {sum(self.published.values())}, in the bag "
            f"{sum(self.in_bag.get(t, 0) for t in self.published)}, lost {lost}; published "
            f"before the node's reader matched (not delivered, not counted) "
            f"{sum(self.inputs_before_match.values())}; UDP receive-buffer drops on this host "
            f"during the run: {'?' if self.udp_rcvbuf_drops is None else self.udp_rcvbuf_drops}",
            *(
                f"    lost on {t}: {n}, published at "
                + _times_text(self.inputs_lost_at_s.get(t, []))
                for t, n in self.inputs_lost.items()
                if n
            ),
            f"  outputs received {sum(self.received.values())}, in the bag "
            f"{sum(self.in_bag.get(t, 0) for t in self.received)}; periods in the bag "
            f"{self.in_bag.get('/wob', 0)} (all period topics agree: {self.periods_consistent})",
            f"  bag {self.bag}" + (f": {self.bag_error}" if self.bag_error else ""),
            f"soak: {'PASS' if self.ok else 'FAIL'}",
        ]
        return "\n".join(lines)


class _Load:
    """Controller-like publisher on every input, counting subscriber on every output."""

    def __init__(self, context: Any) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from drillstring_sim import topics as tp

        self.node = Node("drillstring_sim_soak", context=context)
        self.lock = threading.Lock()
        self.received: dict[str, int] = {}
        self.published: dict[str, int] = {}
        # per input: publication times (s) and identifying values, 16 bytes a message
        self.sent: dict[str, tuple[array, array]] = {}
        self.rtf: list[float] = []
        self.overruns_total = 0
        self.lag_max_s = 0.0
        self.inputs = {
            t.resolved(): (t, self.node.create_publisher(t.msg_class, t.name, t.qos.to_rclpy()))
            for t in tp.INPUT_TOPICS
        }
        for t in tp.OUTPUT_TOPICS:
            if t.name in ("/clock", "/diagnostics"):
                continue
            name = t.resolved()
            self.received[name] = 0
            self.node.create_subscription(
                t.msg_class, t.name, self._counter(name), t.qos.to_rclpy(), raw=True
            )
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)
        from std_msgs.msg import Float64MultiArray

        self.start_inputs: list[float] | None = None  # [t, heave, dx, dy, rot, force] applied
        self.node.create_subscription(Float64MultiArray, "sim/applied_inputs", self._on_applied, 10)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def _counter(self, name: str) -> Any:
        def _on(_data: bytes) -> None:
            with self.lock:
                self.received[name] += 1

        return _on

    def _on_applied(self, msg: Any) -> None:
        with self.lock:
            if self.start_inputs is None:
                self.start_inputs = [float(v) for v in msg.data]

    def _on_diag(self, msg: Any) -> None:
        for status in msg.status:
            if status.name != "drillstring_sim: pacing":
                continue
            values = {kv.key: kv.value for kv in status.values}
            try:
                with self.lock:
                    if int(values.get("steps", "0")) > 0:
                        self.rtf.append(float(values["real_time_factor"]))
                    self.overruns_total = int(values.get("overruns_total", "0"))
                    self.lag_max_s = max(self.lag_max_s, float(values.get("lag_max_s", "0")))
            except (KeyError, ValueError):
                pass

    def publish_all(self, t_s: float) -> None:
        """One controller period: a value on every input, varying slowly from the inputs the
        node applied when the soak began (so that nothing steps)."""
        from geometry_msgs.msg import Vector3
        from std_msgs.msg import Float64

        assert self.start_inputs is not None
        _, heave0, dx0, dy0, rot0, force0 = self.start_inputs[:6]
        w = 2 * math.pi * t_s
        values: dict[str, Any] = {
            "/platform/heave": Float64(data=heave0 + 0.3 * math.sin(w / 11.2)),
            "/platform/drift": Vector3(x=dx0 + 1.0 * math.sin(w / 80.0), y=dy0),
            "/rotary_speed_cmd": Float64(data=rot0 + 0.2 * math.sin(w / 30.0)),
            "/compensator/force_cmd": Float64(data=force0 + 1000.0 * math.sin(w / 20.0)),
            # the block held (issue 19's input: a still drawworks, drilling on or off)
            "/drawworks/block_velocity_cmd": Float64(data=0.0),
        }
        for name, (_, pub) in self.inputs.items():
            msg = values[name]
            pub.publish(msg)
            with self.lock:
                self.published[name] = self.published.get(name, 0) + 1
                times, keys = self.sent.setdefault(name, (array("d"), array("d")))
                times.append(t_s)
                keys.append(float(getattr(msg, KEY_FIELDS.get(name, "data"))))

    def inputs_matched(self) -> bool:
        """Every input publisher has matched a subscription (the node's)."""
        return all(pub.get_subscription_count() > 0 for _, pub in self.inputs.values())

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.executor.shutdown()
        self.node.destroy_node()


def _locate(report: SoakReport, folder: Path, sent: dict[str, tuple[array, array]]) -> None:
    """Match the published inputs with the bag's (``locate_losses``) into the report."""
    from drillstring_sim.bag import read_bag

    series = read_bag(folder, [t for t in sent if report.in_bag.get(t)])
    for topic, (times, keys) in sent.items():
        recorded = series[topic].values(KEY_FIELDS.get(topic, "data")) if topic in series else []
        lost, before = locate_losses(list(zip(times, keys, strict=True)), recorded)
        report.inputs_lost_matched[topic] = len(lost)
        report.inputs_lost_at_s[topic] = lost[:LOST_TIMES_KEPT]
        report.inputs_before_match[topic] = before


def _times_text(times: list[float]) -> str:
    """Publication times (s since the first input) of lost messages, runs within 1 s merged."""
    if not times:
        return "?"
    runs: list[list[float]] = [[times[0], times[0]]]
    for t in times[1:]:
        if t - runs[-1][1] <= 1.0:
            runs[-1][1] = t
        else:
            runs.append([t, t])
    text = ", ".join(f"{a:.2f}" if a == b else f"{a:.2f}-{b:.2f}" for a, b in runs[:8])
    return text + (" ..." if len(runs) > 8 else "") + " s"


def _chunk_count(files: list[Path]) -> int:
    """Chunks in the bag's MCAP files (from their summary statistics)."""
    from mcap.reader import make_reader

    n = 0
    for path in files:
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
        if summary is not None and summary.statistics is not None:
            n += summary.statistics.chunk_count
    return n


def _slope_per_hour(samples: list[tuple[float, float]]) -> float:
    if len(samples) < 2:
        return math.nan
    t = np.asarray([s[0] for s in samples])
    y = np.asarray([s[1] for s in samples])
    return float(np.polyfit(t, y, 1)[0] * 3600.0)


def run_soak(
    duration_s: float,
    *,
    warmup_s: float = 60.0,
    publish_rate_hz: float = 100.0,
    input_rate_hz: float = 50.0,
    overrides: tuple[str, ...] = (),
    out_dir: Path | None = None,
    sample_period_s: float = 5.0,
    startup_timeout_s: float = 120.0,
    progress: Any = None,
    transport: str | None = "UDPv4",
) -> SoakReport:
    """Run the soak; see the module docstring. ``duration_s`` counts from the first output.

    The DDS domain is drawn from ``SOAK_DOMAINS`` (215..232: valid for Fast DDS's port
    arithmetic, above Linux's ephemeral ports, and apart from the 1..101 that test sessions
    use), because a soak that shares its domain with another session on the machine measures
    that session too. ``transport`` sets FASTDDS_BUILTIN_TRANSPORTS for the node and this
    process (None: Fast DDS's default, shared memory plus UDP). UDP is the default: on the
    machine this was written on, with the default transports every delivery between the soak
    process and the node stopped after 3 to 15 s (all topics at once, both directions, the
    node running on), with or without this project's changes; over UDP it did not.
    """
    if not duration_s > warmup_s:
        raise ValueError(f"duration_s ({duration_s}) must exceed warmup_s ({warmup_s})")
    import rclpy
    from rclpy.context import Context

    from drillstring_sim.bag import BagError, bag_info

    domain = random.SystemRandom().choice(SOAK_DOMAINS)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.pop("ROS_STATIC_PEERS", None)
    if transport:
        env["FASTDDS_BUILTIN_TRANSPORTS"] = transport
        os.environ["FASTDDS_BUILTIN_TRANSPORTS"] = transport  # this process's participant
    repo = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (repo, env.get("PYTHONPATH", "")) if p)
    tmp = tempfile.TemporaryDirectory(prefix="drillstring_soak_") if out_dir is None else None
    work = Path(tmp.name) if tmp is not None else Path(out_dir)  # type: ignore[arg-type]
    work.mkdir(parents=True, exist_ok=True)
    bag_dir = work / "bags"
    args = [
        sys.executable,
        "-m",
        "drillstring_sim.node.launch",
        "--ros-args",
        "-p",
        f"bag_dir:={bag_dir}",
        "-p",
        f"publish_rate_hz:={float(publish_rate_hz)}",
    ]
    if overrides:
        args += ["-p", "overrides:=[" + ", ".join(f"'{o}'" for o in overrides) + "]"]
    before = set(bag_dir.iterdir()) if bag_dir.is_dir() else set()
    log_path = work / "node.log"
    log = log_path.open("wb")
    proc = subprocess.Popen(args, env=env, cwd=work, stdout=log, stderr=subprocess.STDOUT)
    ctx = Context()
    rclpy.init(
        context=ctx, domain_id=domain, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO
    )
    load = None
    udp_drops0 = udp_drops1 = None
    sent: dict[str, tuple[array, array]] = {}
    samples: list[tuple[float, float]] = []
    exit_code: int | None = None
    try:
        load = _Load(ctx)
        deadline = time.monotonic() + startup_timeout_s
        while True:
            with load.lock:
                started = load.received.get("/wob", 0) >= 20 and load.start_inputs is not None
            if started and load.inputs_matched():
                break
            if proc.poll() is not None or time.monotonic() > deadline:
                log.flush()
                raise SoakError(
                    "sim_node did not start publishing:\n"
                    + log_path.read_text(errors="replace")[-2000:]
                )
            time.sleep(0.05)
        udp_drops0 = udp_receive_buffer_errors()
        t0 = time.monotonic()
        next_pub = t0
        next_sample = t0
        next_report = t0 + 60.0
        period = 1.0 / input_rate_hz
        while (now := time.monotonic()) < t0 + duration_s:
            if proc.poll() is not None:
                raise SoakError(
                    f"sim_node exited with {proc.returncode} after {now - t0:.0f} s:\n"
                    + log_path.read_text(errors="replace")[-2000:]
                )
            if now >= next_pub:
                load.publish_all(now - t0)
                next_pub += period
                if next_pub < now:  # we fell behind: do not burst to catch up
                    next_pub = now + period
            if now >= next_sample:
                samples.append((now - t0, rss_bytes(proc.pid) / 2**20))
                next_sample += sample_period_s
            if progress is not None and now >= next_report:
                progress(f"soak: {now - t0:.0f} s, RSS {samples[-1][1]:.1f} MiB")
                next_report += 60.0
            time.sleep(max(0.0, min(next_pub, next_sample) - time.monotonic()))
        time.sleep(0.5)  # the last inputs reach the node
        samples.append((time.monotonic() - t0, rss_bytes(proc.pid) / 2**20))
        proc.send_signal(signal.SIGINT)
        try:
            exit_code = proc.wait(60)
        except subprocess.TimeoutExpired:
            proc.kill()
            exit_code = proc.wait(5)
        time.sleep(0.2)
        with load.lock:
            published, received = dict(load.published), dict(load.received)
            rtf, overruns, lag_max = list(load.rtf), load.overruns_total, load.lag_max_s
            sent = dict(load.sent)
        udp_drops1 = udp_receive_buffer_errors()
    finally:
        if load is not None:
            load.close()
        rclpy.try_shutdown(context=ctx)
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        log.close()
    after = [s for s in samples if s[0] >= warmup_s]
    warm = after[0][1] if after else math.nan
    report = SoakReport(
        duration_s=samples[-1][0],
        warmup_s=warmup_s,
        exit_code=exit_code,
        rss_warmup_mib=warm,
        rss_end_mib=samples[-1][1],
        rss_growth_mib_per_h=_slope_per_hour(after),
        rss_samples=samples,
        rss_max_mib=max(s[1] for s in samples),
        rss_growth_late_mib_per_h=_slope_per_hour(after[len(after) // 2 :]),
        real_time_factor_min=min(rtf[1:] or rtf or [math.nan]),
        real_time_factor_mean=float(np.mean(rtf[1:])) if len(rtf) > 1 else math.nan,
        overruns_total=overruns,
        lag_max_s=lag_max,
        published=published,
        received=received,
        udp_rcvbuf_drops=None
        if udp_drops0 is None or udp_drops1 is None
        else udp_drops1 - udp_drops0,
    )
    folders = sorted(p for p in set(bag_dir.iterdir()) - before if p.is_dir())
    if len(folders) != 1:
        report.bag_error = f"expected one bag in {bag_dir}, found {len(folders)}"
    else:
        report.bag = str(folders[0])
        try:
            info = bag_info(folders[0])
            report.in_bag = {t.name: t.message_count for t in info.topics}
            report.bag_chunks = _chunk_count(info.files)
            _locate(report, folders[0], sent)
        except BagError as exc:
            report.bag_error = str(exc)
    (work / "soak.json").write_text(json.dumps(asdict(report), indent=1) + "\n")
    if tmp is not None:
        tmp.cleanup()
    return report


def _run(args: argparse.Namespace) -> int:
    try:
        report = run_soak(
            args.duration,
            warmup_s=args.warmup,
            publish_rate_hz=args.publish_rate,
            input_rate_hz=args.input_rate,
            overrides=tuple(args.set or ()),
            out_dir=args.out,
            progress=lambda text: print(text, flush=True),
            transport=None if args.shm else "UDPv4",
        )
    except (SoakError, ValueError) as exc:
        print(f"soak: {exc}", file=sys.stderr)
        return 1
    print(report.format())
    return 0 if report.ok else 1


def register(subparsers: Any) -> None:
    """Add the ``soak`` sub-command."""
    p = subparsers.add_parser(
        "soak",
        help="long run of the live node under load: memory growth, lost messages",
        description="Run sim_node in real time with a controller-like publisher on every input "
        "and a subscriber on every output; report RSS after the warm-up and at the end, "
        "real-time factor, overruns and the bag's message counts versus published. Exit 0 "
        f"when memory grows less than {MAX_GROWTH_MIB_PER_H:g} MiB/h and no message is lost.",
    )
    p.add_argument(
        "--duration", type=float, default=3600.0, metavar="S", help="wall seconds (default 3600)"
    )
    p.add_argument(
        "--warmup",
        type=float,
        default=60.0,
        metavar="S",
        help="warm-up excluded from the growth (default 60)",
    )
    p.add_argument(
        "--publish-rate",
        type=float,
        default=100.0,
        metavar="HZ",
        help="node output rate (default 100)",
    )
    p.add_argument(
        "--input-rate",
        type=float,
        default=50.0,
        metavar="HZ",
        help="rate of the inputs (default 50)",
    )
    p.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="config override (repeatable)"
    )
    p.add_argument(
        "--shm",
        action="store_true",
        help="Fast DDS's default transports, shared memory and UDP (default: UDP on the "
        "loopback only)",
    )
    p.add_argument(
        "--out", type=Path, default=None, help="keep the bag, node.log and soak.json here"
    )
    p.set_defaults(func=_run)

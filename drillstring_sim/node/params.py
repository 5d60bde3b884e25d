"""Parameters of ``sim_node``: declaration with descriptors, validation, live changes.

Every parameter is declared with a :class:`ParameterDescriptor` (description with the unit, a
range where one applies) so that parameter tools can show them. Floating-point parameters use
dynamic typing so that a params file may write ``publish_rate_hz: 100`` (a YAML integer) as well
as ``100.0``; the type and range are then checked here, once, with a message that names the
parameter, the value and what is allowed.

Each parameter is either read-only (structural: it shapes the model, the topics or the bag, so
it is fixed at start; ``ros2 param set`` is refused with rclpy's "read-only" reason) or live
(``ParamSpec.live``): a set is checked by :func:`validate_params` on the whole new parameter
set, exactly as at start, and refused with the same one-line reason when invalid.

``real_time`` is kept only as a deprecated, read-only alias of ``clock_mode`` (``true`` =
``real_time``, ``false`` = ``fast``), honoured when given and ``clock_mode`` is not.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)

from drillstring_sim.node.clock import CLOCK_MODES

# Output periods shorter than this make no sense with a 1 ms model step and DDS in Python.
MAX_PUBLISH_RATE_HZ = 1000.0
MAX_LOCKSTEP_PERIODS = 1_000_000
# the input topics (table names, docs/architecture.md) that lockstep_wait_for may list
INPUT_TOPIC_NAMES: tuple[str, ...] = (
    "platform/heave",
    "platform/drift",
    "rotary_speed_cmd",
    "compensator/force_cmd",
    "drawworks/block_velocity_cmd",
)


class ParamError(ValueError):
    """A node parameter has a wrong type or a value outside its allowed range."""


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name, default, kind, description and (for floats) the range."""

    name: str
    default: Any
    kind: str  # 'float' | 'int' | 'bool' | 'str' | 'choice' | 'str_array' | 'topic_array'
    description: str
    low: float | None = None
    high: float | None = None
    live: bool = False  # takes effect while running (else read-only: fixed at start)
    choices: tuple[str, ...] = ()  # kind 'choice'

    @property
    def allowed(self) -> str:
        """Human-readable statement of the allowed values."""
        if self.kind == "float":
            return f"a number in [{self.low:g}, {self.high:g}]"
        if self.kind == "int":
            return f"an integer in [{self.low:g}, {self.high:g}]"
        if self.kind == "bool":
            return "true or false"
        if self.kind == "str":
            return "a string"
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        if self.kind == "topic_array":
            return "a list of input topics from " + ", ".join(INPUT_TOPIC_NAMES)
        return "a list of strings 'dotted.key=value'"


PARAM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "config_file",
        "",
        "str",
        "Path of the simulation config YAML; '' = the embedded default config.",
    ),
    ParamSpec(
        "overrides",
        [],
        "str_array",
        "Config overrides, each 'dotted.key=value' (YAML value), applied after the file.",
    ),
    ParamSpec(
        "publish_rate_hz",
        100.0,
        "float",
        "Output rate in Hz; the model's output period numerics.output_period_s is set to "
        "1/publish_rate_hz.",
        0.1,
        MAX_PUBLISH_RATE_HZ,
    ),
    ParamSpec(
        "profile_rate_hz",
        10.0,
        "float",
        "Rate in Hz of seawater/lateral_profile (nav_msgs/Path); at most publish_rate_hz.",
        0.01,
        MAX_PUBLISH_RATE_HZ,
    ),
    # the node loop at high rates (issue 11), see drillstring_sim.node.state
    ParamSpec(
        "compact_state",
        False,
        "bool",
        "Also publish sim/state (std_msgs/Float64MultiArray, fields named in its layout "
        "label): every scalar output of the period and its stamp in one message, every "
        "output period (up to 1 kHz).",
    ),
    ParamSpec(
        "topics_rate_hz",
        0.0,
        "float",
        "Rate in Hz of the per-quantity output topics (wob, bit/speed, ..., joint_states, the "
        "wrenches, sim/applied_inputs); 0 = every output period (publish_rate_hz); at most "
        "publish_rate_hz.",
        0.0,
        MAX_PUBLISH_RATE_HZ,
    ),
    ParamSpec(
        "topics_spread",
        False,
        "bool",
        "With topics_rate_hz below publish_rate_hz: spread the per-quantity topics over the "
        "periods between two of their samples (topic i of n in the periods k with k mod N = "
        "floor(i N / n), N = publish_rate_hz / topics_rate_hz) instead of publishing all of "
        "them in one period; each topic keeps its rate, each message the stamp and values of "
        "its own period. At 1 kHz with the topics at 100 Hz the 17 publications no longer "
        "overrun one period.",
    ),
    ParamSpec(
        "markers_rate_hz",
        0.0,
        "float",
        "Rate in Hz of string/markers and /tf (the 3-D view; building the markers costs "
        "milliseconds); 0 = profile_rate_hz; at most publish_rate_hz.",
        0.0,
        MAX_PUBLISH_RATE_HZ,
    ),
    ParamSpec(
        "publish_at",
        "deadline",
        "choice",
        "clock_mode real_time: 'deadline' publishes a period's outputs when the wall clock "
        "reaches their stamp (one period after they are computed: steady publish times, none "
        "early); 'computed' publishes them as soon as they are computed (one period less "
        "command-to-effect latency, up to one period before their stamp, more jitter).",
        live=True,
        choices=("deadline", "computed"),
    ),
    ParamSpec(
        "thread_priority",
        0,
        "int",
        "Real-time priority (SCHED_FIFO, 1-99) of the stepping thread, as ros2_control's "
        "thread_priority; 0 = the normal scheduler. Needs CAP_SYS_NICE or an rtprio limit "
        "(else a warning and the normal scheduler). Steadier publish times on a busy machine "
        "(docs/ros_interface.md, High rates).",
        0,
        99,
    ),
    ParamSpec(
        "clock_mode",
        "real_time",
        "choice",
        "real_time: paced to the wall clock (times time_scale), sim epoch = wall time at "
        "start; lockstep: advances only on ~/step or, with lockstep_wait_for, when every "
        "listed input has delivered; fast: as fast as possible. /clock is published in "
        "every mode.",
        live=True,
        choices=CLOCK_MODES,
    ),
    ParamSpec(
        "real_time",
        True,
        "bool",
        "Deprecated alias of clock_mode (true = real_time, false = fast), honoured only "
        "when given and clock_mode is not.",
    ),
    ParamSpec(
        "time_scale",
        1.0,
        "float",
        "Simulated seconds per wall-clock second in clock_mode real_time (1 = real time).",
        0.01,
        100.0,
        live=True,
    ),
    ParamSpec(
        "lockstep_periods",
        1,
        "int",
        "Output periods advanced by one ~/step call, or after each complete set of "
        "lockstep_wait_for inputs.",
        1,
        MAX_LOCKSTEP_PERIODS,
        live=True,
    ),
    ParamSpec(
        "lockstep_wait_for",
        [],
        "topic_array",
        "Synchronous lockstep: input topics (table names, e.g. rotary_speed_cmd) that must "
        "each deliver a new message before the next lockstep_periods periods; [] = step "
        "only on ~/step.",
        live=True,
    ),
    ParamSpec(
        "lockstep_timeout_s",
        5.0,
        "float",
        "Synchronous lockstep: longest wait (s) for the listed inputs; then the periods are "
        "stepped with the inputs held and the timeout is reported on /diagnostics.",
        0.001,
        3600.0,
        live=True,
    ),
    ParamSpec(
        "bag_dir",
        "bags",
        "str",
        "Folder under which each session's bag folder <timestamp>/ is created.",
    ),
    ParamSpec(
        "autostart",
        True,
        "bool",
        "Activate at start: step at once. false: configure and stay inactive (paused: /clock "
        "at the initial sim time, nothing stepped, subscribers can match) until `ros2 "
        "lifecycle set /sim_node activate`, ~/pause false or ~/step.",
    ),
    ParamSpec(
        "record",
        True,
        "bool",
        "Record every input and output message to an MCAP bag (rosbag2 layout).",
    ),
    ParamSpec(
        "stale_timeout_s",
        1.0,
        "float",
        "An input with no message for longer than this (s), after its first, is stale: "
        "its last value is held and /diagnostics warns.",
        0.01,
        3600.0,
        live=True,
    ),
    ParamSpec(
        "duration_s",
        0.0,
        "float",
        "Simulated time (s) after which the node finalises the bag and exits; 0 = run until "
        "SIGINT/SIGTERM.",
        0.0,
        1.0e7,
        live=True,
    ),
    ParamSpec(
        "status_period_s",
        10.0,
        "float",
        "Wall seconds between two one-line status logs (sim time, clock mode, real-time "
        "factor, WOB, bit speed, hook load, stroke, stick fraction); 0 = off.",
        0.0,
        86400.0,
        live=True,
    ),
    ParamSpec(
        "on_solver_error",
        "pause",
        "choice",
        "What the node does when the model cannot step (a SolverError that survived every "
        "re-solve): 'pause' (log and report the error, restore the last ~/snapshot or the "
        "initial state, pause; ~/pause false or ~/step goes on) or 'exit' (exit with code 1).",
        choices=("pause", "exit"),
        live=True,
    ),
    # recording robustness (issue 10), see drillstring_sim.node.recorder
    ParamSpec(
        "on_record_error",
        "stop",
        "choice",
        "What the node does when the bag cannot be written (disk full, I/O error): 'stop' "
        "(finalise the bag and exit with code 3) or 'continue' (finalise the bag, keep "
        "simulating unrecorded, exit with code 3 at the end).",
        choices=("stop", "continue"),
    ),
    ParamSpec(
        "record_min_free_mb",
        64.0,
        "float",
        "Free space (MiB) the bag folder's file system needs for recording to start; "
        "recording stops cleanly when less than a quarter of it is left.",
        0.0,
        1.0e6,
    ),
)

SPECS_BY_NAME: dict[str, ParamSpec] = {s.name: s for s in PARAM_SPECS}


@dataclass(frozen=True)
class NodeParams:
    """Validated parameters of the node."""

    config_file: str = ""
    overrides: tuple[str, ...] = ()
    publish_rate_hz: float = 100.0
    profile_rate_hz: float = 10.0
    compact_state: bool = False
    topics_rate_hz: float = 0.0
    topics_spread: bool = False
    markers_rate_hz: float = 0.0
    publish_at: str = "deadline"
    thread_priority: int = 0
    clock_mode: str = "real_time"
    time_scale: float = 1.0
    lockstep_periods: int = 1
    lockstep_wait_for: tuple[str, ...] = ()
    lockstep_timeout_s: float = 5.0
    bag_dir: str = "bags"
    autostart: bool = True
    record: bool = True
    stale_timeout_s: float = 1.0
    duration_s: float = 0.0
    status_period_s: float = 10.0
    on_solver_error: str = "pause"
    on_record_error: str = "stop"
    record_min_free_mb: float = 64.0

    @property
    def real_time(self) -> bool:
        """Whether the node is paced to the wall clock (clock_mode real_time)."""
        return self.clock_mode == "real_time"

    @property
    def output_period_s(self) -> float:
        """Simulated time between two outputs (s)."""
        return 1.0 / self.publish_rate_hz

    @property
    def wall_period_s(self) -> float:
        """Wall-clock time between two outputs when paced (s)."""
        return self.output_period_s / self.time_scale

    @property
    def profile_every(self) -> int:
        """The lateral profile is published every this many output periods."""
        return max(1, round(self.publish_rate_hz / self.profile_rate_hz))

    @property
    def topics_every(self) -> int:
        """The per-quantity output topics are published every this many output periods."""
        if self.topics_rate_hz == 0.0:
            return 1
        return max(1, round(self.publish_rate_hz / self.topics_rate_hz))

    @property
    def markers_every(self) -> int:
        """string/markers and /tf are published every this many output periods."""
        rate = self.markers_rate_hz or self.profile_rate_hz
        return max(1, round(self.publish_rate_hz / rate))

    def model_overrides(self) -> list[str]:
        """Config overrides for load_config: the user's, then the output period."""
        return [*self.overrides, f"numerics.output_period_s={self.output_period_s!r}"]

    def as_dict(self) -> dict[str, Any]:
        """Plain-data form (recorded in the bag beside the config)."""
        return {
            "config_file": self.config_file,
            "overrides": list(self.overrides),
            "publish_rate_hz": self.publish_rate_hz,
            "profile_rate_hz": self.profile_rate_hz,
            "profile_every": self.profile_every,
            "compact_state": self.compact_state,
            "topics_rate_hz": self.topics_rate_hz,
            "topics_every": self.topics_every,
            "topics_spread": self.topics_spread,
            "markers_rate_hz": self.markers_rate_hz,
            "markers_every": self.markers_every,
            "publish_at": self.publish_at,
            "thread_priority": self.thread_priority,
            "clock_mode": self.clock_mode,
            "time_scale": self.time_scale,
            "lockstep_periods": self.lockstep_periods,
            "lockstep_wait_for": list(self.lockstep_wait_for),
            "lockstep_timeout_s": self.lockstep_timeout_s,
            "bag_dir": self.bag_dir,
            "autostart": self.autostart,
            "record": self.record,
            "stale_timeout_s": self.stale_timeout_s,
            "duration_s": self.duration_s,
            "status_period_s": self.status_period_s,
            "on_solver_error": self.on_solver_error,
            "on_record_error": self.on_record_error,
            "record_min_free_mb": self.record_min_free_mb,
        }

    def raw(self) -> dict[str, Any]:
        """The parameter values by name (as declared), for a live re-validation."""
        values = {s.name: getattr(self, s.name) for s in PARAM_SPECS if s.name != "real_time"}
        values["overrides"] = list(self.overrides)
        values["lockstep_wait_for"] = list(self.lockstep_wait_for)
        return values


def descriptor_for(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of one parameter (range for floats, dynamic typing for floats)."""
    desc = ParameterDescriptor(
        name=spec.name,
        description=spec.description
        + ("" if spec.live else " Read-only: fixed at start (restart the node to change it)."),
        read_only=not spec.live,
    )
    if spec.kind == "float":
        desc.dynamic_typing = True  # accept YAML integers; checked in validate_params
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
        ]
        desc.additional_constraints = spec.allowed
    elif spec.kind == "int":
        desc.type = ParameterType.PARAMETER_INTEGER
        desc.integer_range = [
            IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)
        ]
        desc.additional_constraints = spec.allowed
    elif spec.kind == "bool":
        desc.type = ParameterType.PARAMETER_BOOL
    elif spec.kind in ("str", "choice"):
        desc.type = ParameterType.PARAMETER_STRING
        if spec.kind == "choice":
            desc.additional_constraints = spec.allowed
    else:
        desc.type = ParameterType.PARAMETER_STRING_ARRAY
    return desc


def _bad(spec: ParamSpec, value: Any, why: str = "") -> ParamError:
    extra = f" ({why})" if why else ""
    return ParamError(
        f"parameter '{spec.name}': invalid value {value!r}{extra}; allowed: {spec.allowed}"
    )


def _check(spec: ParamSpec, value: Any) -> Any:
    if spec.kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _bad(spec, value, "not a number")
        x = float(value)
        assert spec.low is not None and spec.high is not None
        if not math.isfinite(x) or not spec.low <= x <= spec.high:
            raise _bad(spec, value, "out of range")
        return x
    if spec.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise _bad(spec, value, "not an integer")
        assert spec.low is not None and spec.high is not None
        if not spec.low <= value <= spec.high:
            raise _bad(spec, value, "out of range")
        return int(value)
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise _bad(spec, value, "not a bool")
        return value
    if spec.kind in ("str", "choice"):
        if not isinstance(value, str):
            raise _bad(spec, value, "not a string")
        if spec.kind == "choice" and value not in spec.choices:
            raise _bad(spec, value)
        return value
    if isinstance(value, str) or not all(isinstance(v, str) for v in value):
        raise _bad(spec, value, "not a string array")
    items = tuple(value)
    if spec.kind == "topic_array":
        names = []
        for item in items:
            name = input_table_name(item)
            if name is None:
                raise _bad(spec, item, "not an input topic")
            if name not in names:
                names.append(name)
        return tuple(names)
    for item in items:
        if "=" not in item:
            raise _bad(spec, item, "expected 'dotted.key=value'")
        if item.split("=", 1)[0].strip() == "numerics.output_period_s":
            raise _bad(spec, item, "the output period is set by publish_rate_hz")
    return items


def input_table_name(name: str) -> str | None:
    """``rotary_speed_cmd``, ``/rotary_speed_cmd`` or ``/rig1/rotary_speed_cmd`` -> the table
    name ``rotary_speed_cmd``; None when it names no input topic."""
    stripped = name.strip()
    for table in INPUT_TOPIC_NAMES:
        if stripped in (table, "/" + table) or stripped.endswith("/" + table):
            return table
    return None


def validate_params(values: dict[str, Any], given: set[str] | None = None) -> NodeParams:
    """Check raw parameter values (missing names take defaults) and return NodeParams.

    ``given``: the names the user set (default: the keys of ``values``); the deprecated
    ``real_time`` alias is honoured only when given and ``clock_mode`` is not.
    """
    unknown = set(values) - set(SPECS_BY_NAME)
    if unknown:
        raise ParamError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
    given = set(values) if given is None else given
    checked = {}
    for spec in PARAM_SPECS:
        checked[spec.name] = _check(spec, values.get(spec.name, spec.default))
    real_time = checked.pop("real_time")
    if "real_time" in given and "clock_mode" not in given:
        checked["clock_mode"] = "real_time" if real_time else "fast"
    elif "real_time" in given and real_time != (checked["clock_mode"] == "real_time"):
        raise ParamError(
            f"parameter 'real_time': {real_time!r} contradicts clock_mode "
            f"{checked['clock_mode']!r}; real_time is a deprecated alias: give clock_mode only"
        )
    params = NodeParams(**checked)
    if params.profile_rate_hz > params.publish_rate_hz:
        spec = SPECS_BY_NAME["profile_rate_hz"]
        raise ParamError(
            f"parameter 'profile_rate_hz': invalid value {params.profile_rate_hz!r} (above "
            f"publish_rate_hz = {params.publish_rate_hz:g}); allowed: {spec.allowed} and at "
            "most publish_rate_hz"
        )
    for name in ("topics_rate_hz", "markers_rate_hz"):
        value = getattr(params, name)
        if value > params.publish_rate_hz:
            spec = SPECS_BY_NAME[name]
            raise ParamError(
                f"parameter '{name}': invalid value {value!r} (above publish_rate_hz = "
                f"{params.publish_rate_hz:g}); allowed: {spec.allowed} and at most "
                "publish_rate_hz"
            )
    return params


def declare_params(node: Any) -> NodeParams:
    """Declare every parameter on ``node`` (an rclpy Node) and return them validated.

    rclpy's own checks (type of a statically typed parameter, range of a float) raise their
    exceptions during declaration; they are turned into a ParamError with the same wording as
    validate_params so that the user sees one clear line.
    """
    from rclpy.exceptions import (
        InvalidParameterTypeException,
        InvalidParameterValueException,
    )
    from rclpy.parameter import Parameter

    values: dict[str, Any] = {}
    given = set(getattr(node, "_parameter_overrides", {}))
    for spec in PARAM_SPECS:
        # An empty-list default would be typed BYTE_ARRAY: declare the array by its type.
        is_array = spec.kind in ("str_array", "topic_array")
        default = Parameter.Type.STRING_ARRAY if is_array else spec.default
        try:
            param = node.declare_parameter(spec.name, default, descriptor_for(spec))
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            raise ParamError(_rclpy_reason(spec, exc)) from None
        value = param.value
        if is_array and value is None:
            value = []
        values[spec.name] = value
    if "real_time" in given:
        node.get_logger().warning(
            "parameter 'real_time' is deprecated: use clock_mode (real_time | lockstep | fast)"
        )
    return validate_params(values, given)


def parameter_value(param: Any) -> Any:
    """The Python value of an rclpy Parameter as validate_params expects it."""
    value = param.value
    spec = SPECS_BY_NAME.get(param.name)
    if spec is not None and spec.kind in ("str_array", "topic_array"):
        return [] if value is None else list(value)
    return value


def validate_update(current: NodeParams, changed: dict[str, Any]) -> NodeParams:
    """The parameters after a live ``ros2 param set`` of ``changed``, validated as at start.

    Raises ParamError with the reason (a read-only parameter, or the validation message).
    """
    for name in changed:
        spec = SPECS_BY_NAME.get(name)
        if spec is not None and not spec.live:
            raise ParamError(f"parameter '{name}' is read-only (fixed at start)")
    values = current.raw()
    values.update({k: v for k, v in changed.items() if k in SPECS_BY_NAME})
    return validate_params(values, given=set(values) - {"real_time"})


def _rclpy_reason(spec: ParamSpec, exc: Exception) -> str:
    """One line from rclpy's declaration exceptions, in the wording of validate_params."""
    text = " ".join(str(exc).split())
    value = re.search(r"Invalid parameter value \((.*?)\) for parameter", text)
    if value:
        return str(_bad(spec, value.group(1), "out of range"))
    typed = re.search(r"to '(.*)' of type '(\w+)', expecting type '(?:Type\.)?(\w+)'", text)
    if typed:
        got, expected = typed.group(2), typed.group(3)
        return str(_bad(spec, typed.group(1), f"type {got}, expected {expected}"))
    return f"parameter '{spec.name}': {text}; allowed: {spec.allowed}"


# -- the shipped params file (config/sim_node.params.yaml) ---------------------------------------

PARAMS_YAML_HEADER = """\
# Parameters of sim_node, with their defaults: a ROS 2 params file.
# Generated from drillstring_sim/node/params.py (PARAM_SPECS) by
#   python -m drillstring_sim.node.params --yaml > config/sim_node.params.yaml
# (make docs); edit the specs, not this file (a test checks that the two agree).
# Use: ros2 run drillstring_sim sim_node --ros-args --params-file sim_node.params.yaml
#      ros2 launch drillstring_sim sim.launch.py params_file:=my.params.yaml
# The section /**/sim_node applies to a node named sim_node in any namespace.
"""


def _yaml_scalar(value: Any) -> str:
    """One parameter value as a YAML flow scalar/sequence (floats keep their decimal point)."""
    import yaml

    if isinstance(value, float):
        return repr(value)  # 100.0, 1e-05: a YAML float, never an integer
    text = yaml.safe_dump(value, default_flow_style=True, width=10**6)
    return text.removesuffix("...\n").strip()


def params_yaml(node_name: str = "sim_node", width: int = 100) -> str:
    """The params file of every parameter in PARAM_SPECS: default value, meaning, allowed values.

    Written commented out: a parameter whose default cannot be written in a params file (an
    empty list has no type for rcl's parser), and a deprecated one (described "Deprecated ...":
    the file would count as giving it).
    """
    import textwrap

    lines = [PARAMS_YAML_HEADER.rstrip("\n"), f"/**/{node_name}:", "  ros__parameters:"]
    indent = "    "
    for i, spec in enumerate(PARAM_SPECS):
        if i:
            lines.append("")
        text = f"{spec.description} Allowed: {spec.allowed}."
        lines += textwrap.wrap(
            text, width=width, initial_indent=f"{indent}# ", subsequent_indent=f"{indent}# "
        )
        if isinstance(spec.default, (list, tuple)) and not spec.default:
            lines.append(
                f"{indent}# {spec.name}: [...]  (default: []; rcl cannot read an empty list)"
            )
        elif spec.description.lower().startswith("deprecated"):
            lines.append(f"{indent}# {spec.name}: {_yaml_scalar(spec.default)}  (deprecated)")
        else:
            lines.append(f"{indent}{spec.name}: {_yaml_scalar(spec.default)}")
    return "\n".join(lines) + "\n"


def _main(argv: list[str] | None = None) -> int:
    """``python -m drillstring_sim.node.params --yaml``: print the params file."""
    import argparse

    parser = argparse.ArgumentParser(
        prog="python -m drillstring_sim.node.params",
        description="Print the sim_node params file generated from the parameter specs.",
    )
    parser.add_argument("--yaml", action="store_true", help="print the params YAML (default)")
    parser.parse_args(argv)
    print(params_yaml(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(_main())

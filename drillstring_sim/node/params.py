"""Parameters of ``sim_node``: declaration with descriptors, and validation.

Every parameter is declared with a :class:`ParameterDescriptor` (description with the unit, a
range where one applies) so that parameter tools can show them. Floating-point parameters use
dynamic typing so that a params file may write ``publish_rate_hz: 100`` (a YAML integer) as well
as ``100.0``; the type and range are then checked here, once, with a message that names the
parameter, the value and what is allowed.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, ParameterType

# Output periods shorter than this make no sense with a 1 ms model step and DDS in Python.
MAX_PUBLISH_RATE_HZ = 1000.0


class ParamError(ValueError):
    """A node parameter has a wrong type or a value outside its allowed range."""


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name, default, kind, description and (for floats) the range."""

    name: str
    default: Any
    kind: str  # 'float' | 'bool' | 'str' | 'str_array'
    description: str
    low: float | None = None
    high: float | None = None

    @property
    def allowed(self) -> str:
        """Human-readable statement of the allowed values."""
        if self.kind == "float":
            return f"a number in [{self.low:g}, {self.high:g}]"
        if self.kind == "bool":
            return "true or false"
        if self.kind == "str":
            return "a string"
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
    ParamSpec(
        "real_time",
        True,
        "bool",
        "true: paced to the wall clock (times time_scale); false: as fast as possible, "
        "sim time published on /clock.",
    ),
    ParamSpec(
        "time_scale",
        1.0,
        "float",
        "Simulated seconds per wall-clock second when real_time is true (1 = real time).",
        0.01,
        100.0,
    ),
    ParamSpec(
        "bag_dir",
        "bags",
        "str",
        "Folder under which each session's bag folder <timestamp>/ is created.",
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
    ),
    ParamSpec(
        "duration_s",
        0.0,
        "float",
        "Simulated time (s) after which the node finalises the bag and exits; 0 = run until "
        "SIGINT/SIGTERM.",
        0.0,
        1.0e7,
    ),
    # recording robustness (issue 10), see drillstring_sim.node.recorder
    ParamSpec(
        "on_record_error",
        "stop",
        "str",
        "What the node does when the bag cannot be written (disk full, I/O error): 'stop' "
        "(finalise the bag and exit with code 3) or 'continue' (finalise the bag, keep "
        "simulating unrecorded, exit with code 3 at the end).",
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
    real_time: bool = True
    time_scale: float = 1.0
    bag_dir: str = "bags"
    record: bool = True
    stale_timeout_s: float = 1.0
    duration_s: float = 0.0
    on_record_error: str = "stop"
    record_min_free_mb: float = 64.0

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
            "real_time": self.real_time,
            "time_scale": self.time_scale,
            "bag_dir": self.bag_dir,
            "record": self.record,
            "stale_timeout_s": self.stale_timeout_s,
            "duration_s": self.duration_s,
            "on_record_error": self.on_record_error,
            "record_min_free_mb": self.record_min_free_mb,
        }


def descriptor_for(spec: ParamSpec) -> ParameterDescriptor:
    """The ParameterDescriptor of one parameter (range for floats, dynamic typing for floats)."""
    desc = ParameterDescriptor(name=spec.name, description=spec.description)
    if spec.kind == "float":
        desc.dynamic_typing = True  # accept YAML integers; checked in validate_params
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(spec.low), to_value=float(spec.high), step=0.0)
        ]
        desc.additional_constraints = spec.allowed
    elif spec.kind == "bool":
        desc.type = ParameterType.PARAMETER_BOOL
    elif spec.kind == "str":
        desc.type = ParameterType.PARAMETER_STRING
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
    if spec.kind == "bool":
        if not isinstance(value, bool):
            raise _bad(spec, value, "not a bool")
        return value
    if spec.kind == "str":
        if not isinstance(value, str):
            raise _bad(spec, value, "not a string")
        return value
    if isinstance(value, str) or not all(isinstance(v, str) for v in value):
        raise _bad(spec, value, "not a string array")
    items = tuple(value)
    for item in items:
        if "=" not in item:
            raise _bad(spec, item, "expected 'dotted.key=value'")
        if item.split("=", 1)[0].strip() == "numerics.output_period_s":
            raise _bad(spec, item, "the output period is set by publish_rate_hz")
    return items


def validate_params(values: dict[str, Any]) -> NodeParams:
    """Check raw parameter values (missing names take defaults) and return NodeParams."""
    unknown = set(values) - set(SPECS_BY_NAME)
    if unknown:
        raise ParamError(f"unknown parameter(s): {', '.join(sorted(unknown))}")
    checked = {}
    for spec in PARAM_SPECS:
        checked[spec.name] = _check(spec, values.get(spec.name, spec.default))
    params = NodeParams(**checked)
    if params.on_record_error not in ("stop", "continue"):
        raise _bad(SPECS_BY_NAME["on_record_error"], params.on_record_error, "not stop|continue")
    if params.profile_rate_hz > params.publish_rate_hz:
        spec = SPECS_BY_NAME["profile_rate_hz"]
        raise ParamError(
            f"parameter 'profile_rate_hz': invalid value {params.profile_rate_hz!r} (above "
            f"publish_rate_hz = {params.publish_rate_hz:g}); allowed: {spec.allowed} and at "
            "most publish_rate_hz"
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
    for spec in PARAM_SPECS:
        # An empty-list default would be typed BYTE_ARRAY: declare the array by its type.
        default = Parameter.Type.STRING_ARRAY if spec.kind == "str_array" else spec.default
        try:
            param = node.declare_parameter(spec.name, default, descriptor_for(spec))
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            raise ParamError(_rclpy_reason(spec, exc)) from None
        value = param.value
        if spec.kind == "str_array" and value is None:
            value = []
        values[spec.name] = value
    return validate_params(values)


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

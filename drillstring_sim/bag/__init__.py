"""rosbag2-layout MCAP bags: writer, reader, repair. Knows nothing about drill strings.

See ``docs/architecture.md`` (Bag API) and the module docstrings for the exact layout.
"""

from __future__ import annotations

from .errors import BagCorruptError, BagError, BagReadError, BagRepairError, BagWriteError
from .msgdefs import MessageTypeError, get_message_class, ros2msg_schema, type_hash
from .reader import (
    BagInfo,
    CheckReport,
    TopicInfo,
    TopicSeries,
    bag_info,
    check_bag,
    decode_float64,
    format_bag_info,
    read_bag,
    read_float64,
    read_payloads,
    read_raw,
)
from .repair import RepairReport, finish_in_place, repair_bag
from .writer import (
    DEFAULT_QOS_PROFILE,
    DEFAULT_QOS_YAML,
    BagWriter,
    qos_profiles_to_yaml,
)

__all__ = [
    "DEFAULT_QOS_PROFILE",
    "DEFAULT_QOS_YAML",
    "BagCorruptError",
    "BagError",
    "BagInfo",
    "BagReadError",
    "BagRepairError",
    "BagWriteError",
    "BagWriter",
    "CheckReport",
    "MessageTypeError",
    "RepairReport",
    "TopicInfo",
    "TopicSeries",
    "bag_info",
    "check_bag",
    "decode_float64",
    "finish_in_place",
    "format_bag_info",
    "get_message_class",
    "qos_profiles_to_yaml",
    "read_bag",
    "read_float64",
    "read_payloads",
    "read_raw",
    "repair_bag",
    "ros2msg_schema",
    "type_hash",
]

"""The bag session contract: what a ``sim_node`` bag holds besides the topic table, and how.

The node (:class:`~drillstring_sim.node.sim_node.SimNode`) writes these and
:mod:`.resim` reads them back to re-run the model of a bag, so both sides take the names, the
layouts and the conversions from here:

- ``/sim/config`` (:data:`CONFIG_TOPIC`, latched, std_msgs/String): the session as YAML
  (:func:`session_config_yaml`): resolved config, node parameters, namespace, and the node's
  name, resolved topic names and time base;
- ``/sim/step_inputs`` (:data:`STEP_INPUTS_TOPIC`, recorded only,
  std_msgs/Float64MultiArray): what the stepping loop handed to ``Simulator.advance`` in each
  period (:func:`step_inputs_row` / :func:`fields_from_row`);
- ``/sim/events`` (:data:`EVENTS_TOPIC`, std_msgs/String): reset / snapshot / restore /
  solver_error markers as YAML (:func:`event_text`), replayed at the same period;
- the output topics of the table that the stepping loop publishes (:func:`output_topics`,
  :func:`output_messages`: topics.py's conversion);
- the bag folder: ``bag_dir/<UTC timestamp>/`` (:func:`new_bag_folder`).

No ROS is imported here (topics.py's conversion imports the message classes when called).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

if TYPE_CHECKING:
    from drillstring_sim.node.params import NodeParams

__all__ = [
    "CONFIG_QOS_YAML",
    "CONFIG_TOPIC",
    "EVENTS_TOPIC",
    "STEP_INPUTS_TOPIC",
    "STEP_INPUT_FIELDS",
    "event_text",
    "fields_from_row",
    "new_bag_folder",
    "output_messages",
    "output_topics",
    "session_config_yaml",
    "step_inputs_row",
]

# Recorded only (not published): what the stepping loop handed to Simulator.advance in each
# period, NaN where the field was None (the config's embedded motion drove the model).
# Layout: [t_start_s, heave_m, drift_x_m, drift_y_m, rotary_speed_rad_s, compensator_force_n,
# block_velocity_m_s] (the drawworks command of issue 19; a bag recorded before it holds the
# first six values).
STEP_INPUTS_TOPIC = "/sim/step_inputs"
STEP_INPUT_FIELDS = (
    "heave_m",
    "drift_x_m",
    "drift_y_m",
    "rotary_speed_rad_s",
    "compensator_force_n",
    "block_velocity_m_s",
)
# Latched (transient local), published once and recorded: the resolved config and the node
# parameters as YAML, so that resim can rebuild the model of a bag.
CONFIG_TOPIC = "/sim/config"
CONFIG_QOS_YAML = """\
- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
  deadline: {sec: 9223372036, nsec: 854775807}
  lifespan: {sec: 9223372036, nsec: 854775807}
  liveliness: automatic
  liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}
  avoid_ros_namespace_conventions: false
"""
# Published and recorded: markers of reset / snapshot / restore (YAML: event, period index,
# model time, new time base), so that resim replays them at the same period.
EVENTS_TOPIC = "/sim/events"


def step_inputs_row(t_start_s: float, fields: dict[str, float]) -> list[float]:
    """The /sim/step_inputs data of one period (NaN where the embedded motion drove)."""
    return [t_start_s] + [float(fields.get(k, math.nan)) for k in STEP_INPUT_FIELDS]


def fields_from_row(row: list[float] | np.ndarray) -> dict[str, float]:
    """Inverse of :func:`step_inputs_row` (without the time): NaN entries are left out; a row
    of a bag recorded before the drawworks (one value fewer) has no block velocity."""
    if len(row) - 1 not in (len(STEP_INPUT_FIELDS) - 1, len(STEP_INPUT_FIELDS)):
        raise ValueError(
            f"/sim/step_inputs row of {len(row)} values, expected {1 + len(STEP_INPUT_FIELDS)} "
            f"(t_start_s, {', '.join(STEP_INPUT_FIELDS)})"
        )
    values = zip(STEP_INPUT_FIELDS, row[1:], strict=False)
    return {k: float(v) for k, v in values if not math.isnan(v)}


def session_config_yaml(
    cfg: Any, params: NodeParams, namespace: str = "/", extra: dict[str, Any] | None = None
) -> str:
    """The YAML recorded on /sim/config: resolved config, node parameters, namespace and
    ``extra`` (the node's name, resolved topic names and time base)."""
    from drillstring_sim import config as config_mod
    from drillstring_sim.node.recorder import shareable_node_params

    return yaml.safe_dump(
        {
            "config": config_mod.to_dict(cfg),
            "node": shareable_node_params(params.as_dict()),
            "namespace": namespace,
            **(extra or {}),
        },
        sort_keys=False,
        default_flow_style=None,
    )


def output_topics() -> list[Any]:
    """The table's output topics that the stepping loop publishes (not /diagnostics, /clock)."""
    from drillstring_sim import topics as tp

    return [t for t in tp.OUTPUT_TOPICS if t.name not in ("/diagnostics", "/clock")]


def output_messages(
    out: Any,
    include_profile: bool,
    stamp_ns: int | None = None,
    only: frozenset[str] | None = None,
) -> list[tuple[str, Any]]:
    """One period's output messages by table name (topics.py's conversion), stamped
    ``stamp_ns`` (default: the model time); ``only``: just these topics (None: all)."""
    from drillstring_sim import topics as tp

    return tp.outputs_to_messages(
        out, include_profile=include_profile, stamp_ns=stamp_ns, only=only
    )


def new_bag_folder(bag_dir: Path) -> Path:
    """``bag_dir/<UTC timestamp>/`` (with a suffix if that exists already)."""
    stamp = time.strftime("%Y%m%d_%H%M%S", time.gmtime())
    folder = bag_dir / stamp
    n = 1
    while folder.exists():
        folder = bag_dir / f"{stamp}_{n}"
        n += 1
    return folder


def event_text(name: str, period: int, model_t_s: float, time_base_ns: int) -> str:
    """The sim/events marker of ``name`` before period ``period`` (YAML flow mapping: event,
    period, model time, the time base from then on)."""
    return yaml.safe_dump(
        {
            "event": name,
            "period": period,
            "model_t_s": float(model_t_s),
            "time_base_ns": time_base_ns,
        },
        default_flow_style=True,
    ).strip()

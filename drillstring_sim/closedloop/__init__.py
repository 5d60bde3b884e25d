"""The closed loop in one process: control laws on the model at model speed.

:class:`ClosedLoop` (:mod:`.loop`) takes a :class:`~drillstring_sim.model.Simulator` and
:class:`~drillstring_sim.control.SampledController` objects and closes the loop through the
sampled-data contract of sim_node's synchronous lockstep (the outputs of period k, the command
applied over period k + 1, the same stamps and measurement conversion), so that it gives the
ROS lockstep's commands and outputs bit for bit at the speed of the model. The HIL bench's
``--in-process`` runs, the controller sweeps and the Gymnasium environments are built on it
(docs/controllers.md, "In process").

:func:`reference_laws` builds the reference controllers of a scenario (node names and their
parameters, control/reference.py) from a configuration, tuned from ``config.to_dict(cfg)`` as
the nodes tune from ``/sim/config``.

What the room may import: the model (the simulator and its types), control/ (the laws),
measurements (what the rig measures: the one conversion the ROS loop uses too) and config/ (the
resolved configuration the laws are tuned from); nothing of ROS.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from drillstring_sim.control import SampledController

from .loop import COMMAND_INPUTS, ClosedLoop, LoopSample, sample_time_s, stamp_ns

__all__ = [
    "COMMAND_INPUTS",
    "ClosedLoop",
    "LoopSample",
    "reference_laws",
    "sample_time_s",
    "stamp_ns",
]


def reference_laws(
    cfg: Any, controllers: Iterable[tuple[str, Mapping[str, Any]]]
) -> list[SampledController]:
    """The reference control laws ``[(node name, parameters), ...]`` tuned from ``cfg``.

    ValueError (one line) for an unknown controller or parameter, or a value out of range."""
    from drillstring_sim.config import to_dict
    from drillstring_sim.control.reference import reference_controller

    config = to_dict(cfg)
    return [reference_controller(name).build(config, params) for name, params in controllers]

"""Reference control laws for hardware-in-the-loop tests, without ROS and without the model.

Each law is a :class:`~drillstring_sim.control.base.SampledController`:
``update(t_s, measurements) -> commands`` with dictionaries of floats. The ROS nodes, the
scenario runner and the unit tests drive the same objects.

- :class:`SoftTorque`: stick-slip mitigation by torsional impedance control of the top drive
  (Kyllingstad & Nessjoen 2009; Dwars 2015).
- :class:`ActiveHeaveCompensation`: feed-forward from the motion reference unit, an
  earth-frame position PI, a stroke guard and a hook-load limiter, on top of the passive
  compensator.
- :class:`AutoDriller`: WOB / ROP / torque modes on the drawworks' block velocity, the
  smallest feed applied, with the rig's tare procedure (pick up, tare, set down).
- :mod:`.tuning`: the string's torsional and axial, the compensator's and the drawworks'
  properties and the plant's actuator limits from a resolved configuration (``sim/config``),
  for automatic tuning.
- :mod:`.parameters`: the parameters of the reference controller nodes, as data (the nodes
  declare them, scenario files are checked against them).
- :mod:`.reference`: the reference controllers by name, their law built from those parameters
  (one builder for the ROS nodes and the in-process loop).

What the room may import: the standard library and numpy, nothing else of drillstring_sim
(neither ROS nor the model: a law sees only what a rig measures and its nameplates, handed in
as dictionaries), so the same law runs in a unit test, a ROS node and an in-process loop.
"""

from .ahc import ActiveHeaveCompensation, AhcGains
from .autodriller import AutoDriller, AutoDrillerGains, Procedure, Setpoints
from .base import SampledController
from .softtorque import SoftTorque, SoftTorqueGains
from .tuning import (
    ActuatorLimits,
    AxialProperties,
    CompensatorProperties,
    DrawworksProperties,
    TorsionalProperties,
    actuator_limits,
    axial_properties,
    compensator_properties,
    drawworks_properties,
    heave_period_s,
    parse_nameplate_factors,
    torsional_properties,
    with_nameplate_factors,
)

__all__ = [
    "ActiveHeaveCompensation",
    "ActuatorLimits",
    "AhcGains",
    "AutoDriller",
    "AutoDrillerGains",
    "AxialProperties",
    "CompensatorProperties",
    "DrawworksProperties",
    "Procedure",
    "SampledController",
    "Setpoints",
    "SoftTorque",
    "SoftTorqueGains",
    "TorsionalProperties",
    "actuator_limits",
    "axial_properties",
    "compensator_properties",
    "drawworks_properties",
    "heave_period_s",
    "parse_nameplate_factors",
    "torsional_properties",
    "with_nameplate_factors",
]

"""Reference control laws for hardware-in-the-loop tests, without ROS and without the model.

Each law is a :class:`~drillstring_sim.control.base.SampledController`:
``update(t_s, measurements) -> commands`` with dictionaries of floats. The ROS nodes, the
scenario runner and the unit tests drive the same objects.

- :class:`SoftTorque`: stick-slip mitigation by torsional impedance control of the top drive
  (Kyllingstad & Nessjoen 2009; Dwars 2015).
- :class:`ActiveHeaveCompensation`: feed-forward from the motion reference unit plus hook-load
  feedback, on top of the passive compensator.
- :class:`AutoDriller`: WOB / ROP / torque modes on the drawworks' block velocity, the
  smallest feed applied, with the rig's tare procedure (pick up, tare, set down).
- :mod:`.tuning`: the string's torsional and axial, the compensator's and the drawworks'
  properties from a resolved configuration (``sim/config``), for automatic tuning.

What the room may import: the standard library and numpy, nothing else of drillstring_sim
(neither ROS nor the model: a law sees only what a rig measures and its nameplates, handed in
as dictionaries), so the same law runs in a unit test, a ROS node and an in-process loop.
"""

from .ahc import ActiveHeaveCompensation, AhcGains
from .autodriller import AutoDriller, AutoDrillerGains, Procedure, Setpoints
from .base import SampledController
from .softtorque import SoftTorque, SoftTorqueGains
from .tuning import (
    AxialProperties,
    CompensatorProperties,
    DrawworksProperties,
    TorsionalProperties,
    axial_properties,
    compensator_properties,
    drawworks_properties,
    heave_period_s,
    torsional_properties,
)

__all__ = [
    "ActiveHeaveCompensation",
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
    "axial_properties",
    "compensator_properties",
    "drawworks_properties",
    "heave_period_s",
    "torsional_properties",
]

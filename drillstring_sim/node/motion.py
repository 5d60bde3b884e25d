"""``platform/motion``: the rig floor's motion as a motion reference unit (MRU) reports it.

An active heave compensator is fed by an MRU on the rig: heave and heave rate (and the vessel's
horizontal offset). ``sim_node`` publishes them, stamped with the output period they belong to,
as ``nav_msgs/Odometry`` of frame ``rig_floor`` in frame ``sea_level`` (REP-103, z up). The
values are those of :class:`drillstring_sim.measurements.Mru`, the one MRU of every closed loop
(its sensor model: config ``sensors``, noise, delay and bias drift, all zero by default):

- ``pose.pose.position``: ``x``, ``y`` = drift (m), ``z`` = heave (m, up positive); with the
  ideal MRU (the default) exactly the values ``sim/applied_inputs`` records for the period;
- ``twist.twist.linear``: their rates (m/s), the backward difference over the output period
  (what an MRU's own differentiation gives; it lags the true rate by half a period, 5 ms at
  100 Hz, a 0.2 degree phase lag at an 8 s heave period; without the white noise, see
  measurements.py). The first period after a start or a reset has no previous sample and
  reports a zero rate; a restore brings back the MRU's state of the snapshot (its delay line
  and last sample, through ``SimNode.add_state_hook``), so the samples repeat bit for bit;
- orientation identity (the model has no roll or pitch), covariances zero.

The output is added to a :class:`~drillstring_sim.node.sim_node.SimNode` through its
``register_output`` / ``add_producer`` extension points (:func:`attach`). It is published every
output period (up to 1 kHz), so the node serialises it with :class:`OdometryEncoder` (the CDR
bytes of a template with the stamp and the six values written in) instead of building and
serialising an Odometry: at 1 kHz that took about a sixth of the stepping thread (py-spy).
"""

from __future__ import annotations

import struct
from typing import Any

from drillstring_sim import topics as tp
from drillstring_sim.measurements import Mru, MruSpec
from drillstring_sim.node.state import EncoderError

__all__ = ["MOTION_TOPIC", "MOTION_TYPE", "MotionReference", "OdometryEncoder", "attach"]

MOTION_TOPIC = "platform/motion"
MOTION_TYPE = "nav_msgs/msg/Odometry"


class MotionReference:
    """Builds the ``platform/motion`` message of each period from the model outputs, through
    the session's :class:`~drillstring_sim.measurements.Mru` (one call per period, in order)."""

    def __init__(self, period_s: float, spec: MruSpec | None = None) -> None:
        from nav_msgs.msg import Odometry

        self._Odometry = Odometry
        self.period_s = float(period_s)
        self.mru = Mru(self.period_s, spec)
        self._encoder: OdometryEncoder | None = None

    def _values(self, out: Any) -> tuple[float, float, float, float, float, float]:
        """(x, y, z, rate x, rate y, rate z) of the period; advances the MRU."""
        return self.mru.sample(out)

    def message(self, out: Any, t_ns: int) -> Any:
        """The Odometry of one period (``out``: the model's StepOutputs)."""
        return odometry_message(self._Odometry, t_ns, self._values(out))

    def encode(self, out: Any, t_ns: int) -> bytes:
        """The serialised Odometry of one period: the bytes of ``serialize_message(
        self.message(out, t_ns))``, without building the message."""
        if self._encoder is None:
            self._encoder = OdometryEncoder()
        return self._encoder.encode(t_ns, self._values(out))


def odometry_message(odometry_cls: Any, t_ns: int, values: tuple[float, ...]) -> Any:
    """``platform/motion``: frame rig_floor in sea_level; pose position = values[0:3], twist
    linear = values[3:6], orientation identity, covariances zero."""
    msg = odometry_cls()
    msg.header.stamp = tp.stamp_from_ns(t_ns)
    msg.header.frame_id = tp.PROFILE_FRAME
    msg.child_frame_id = tp.TOP_FRAME
    msg.pose.pose.position.x = values[0]
    msg.pose.pose.position.y = values[1]
    msg.pose.pose.position.z = values[2]
    msg.pose.pose.orientation.w = 1.0
    msg.twist.twist.linear.x = values[3]
    msg.twist.twist.linear.y = values[4]
    msg.twist.twist.linear.z = values[5]
    return msg


class OdometryEncoder:
    """Serialised ``platform/motion`` (nav_msgs/Odometry with fixed frames), built fast.

    rclpy serialises a probe once, whose sentinel stamp and values locate the bytes to write;
    :meth:`encode` writes the period's into a copy of the template. Equal, byte for byte, to
    ``serialize_message(odometry_message(...))`` (checked at construction: an rclpy that lays
    the message out otherwise raises EncoderError; tests/test_node_state.py compares them).
    """

    _SEC = 0x5A5A5A03  # sentinel stamp (no other int32 of the probe equals it)
    _NSEC = 0x2A5A5A04
    _PROBE = (1.0e6 + 0.125, 2.0e6 + 0.125, 3.0e6 + 0.125, 4.0e6 + 0.125, 5.0e6 + 0.125, 6.125e6)

    def __init__(self) -> None:
        from nav_msgs.msg import Odometry
        from rclpy.serialization import serialize_message

        t_ns = self._SEC * 1_000_000_000 + self._NSEC
        buf = bytes(serialize_message(odometry_message(Odometry, t_ns, self._PROBE)))
        stamp = buf.find(struct.pack("<iI", self._SEC, self._NSEC))
        offsets = [buf.find(struct.pack("<d", v)) for v in self._PROBE]
        if buf[:2] != b"\x00\x01" or stamp < 0 or min(offsets) < 0:
            raise EncoderError("rclpy serialises nav_msgs/Odometry differently than expected")
        self._template = buf
        self._stamp = stamp
        self._offsets = offsets
        check = (-1.5, 2.25, -3.0, 0.5, -0.75, 1.0e-3)
        if self.encode(12_345_678_901, check) != bytes(
            serialize_message(odometry_message(Odometry, 12_345_678_901, check))
        ):
            raise EncoderError("nav_msgs/Odometry is not laid out at fixed offsets")

    def encode(self, t_ns: int, values: tuple[float, ...]) -> bytes:
        """The serialised Odometry stamped ``t_ns`` (>= 0) with ``values`` (see
        :func:`odometry_message`)."""
        buf = bytearray(self._template)
        struct.pack_into("<iI", buf, self._stamp, t_ns // 1_000_000_000, t_ns % 1_000_000_000)
        for off, v in zip(self._offsets, values, strict=True):
            struct.pack_into("<d", buf, off, v)
        return bytes(buf)


def attach(sim_node: Any) -> str:
    """Add ``platform/motion`` to a SimNode (before it starts); returns the resolved name."""
    mru = MotionReference(sim_node.params.output_period_s, MruSpec.from_config(sim_node.cfg))
    resolved = sim_node.register_output(MOTION_TOPIC, MOTION_TYPE, tp.QOS_STREAM)

    def _produce(out: Any, t_ns: int, k: int) -> list[tuple[str, Any]]:
        return [(MOTION_TOPIC, mru.encode(out, t_ns))]  # serialised: SimNode._emit sends bytes

    sim_node.add_producer(_produce)
    sim_node.add_state_hook(mru.mru.save_state, mru.mru.restore_state)
    return resolved

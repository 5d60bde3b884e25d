"""``platform/motion``: the rig floor's motion as a motion reference unit (MRU) reports it.

An active heave compensator is fed by an MRU on the rig: heave and heave rate (and the vessel's
horizontal offset). ``sim_node`` publishes them, stamped with the output period they belong to,
as ``nav_msgs/Odometry`` of frame ``rig_floor`` in frame ``sea_level`` (REP-103, z up):

- ``pose.pose.position``: ``x``, ``y`` = applied drift (m), ``z`` = applied heave (m, up
  positive), exactly the values ``sim/applied_inputs`` records for the period;
- ``twist.twist.linear.z``: heave rate (m/s), the backward difference of the applied heave over
  the output period (what an MRU's own differentiation gives; it lags the true rate by half a
  period, 5 ms at 100 Hz, a 0.2 degree phase lag at an 8 s heave period); ``linear.x``/``y``
  the drift rates alike. The first period after a start, a reset or a restore has no previous
  sample and reports a zero rate;
- orientation identity (the model has no roll or pitch), covariances zero.

The output is added to a :class:`~drillstring_sim.node.sim_node.SimNode` through its
``register_output`` / ``add_producer`` extension points (:func:`attach`).
"""

from __future__ import annotations

from typing import Any

from drillstring_sim import topics as tp

__all__ = ["MOTION_TOPIC", "MOTION_TYPE", "MotionReference", "attach"]

MOTION_TOPIC = "platform/motion"
MOTION_TYPE = "nav_msgs/msg/Odometry"


class MotionReference:
    """Builds the ``platform/motion`` message of each period from the model outputs."""

    def __init__(self, period_s: float) -> None:
        from nav_msgs.msg import Odometry

        self._Odometry = Odometry
        self.period_s = float(period_s)
        self._last: tuple[float, float, float, float] | None = None  # t, x, y, heave

    def message(self, out: Any, t_ns: int) -> Any:
        """The Odometry of one period (``out``: the model's StepOutputs)."""
        now = (float(out.t_s), float(out.drift_x_m), float(out.drift_y_m), float(out.heave_m))
        rates = (0.0, 0.0, 0.0)
        last = self._last
        if last is not None and now[0] > last[0]:
            dt = now[0] - last[0]
            rates = tuple((now[i] - last[i]) / dt for i in (1, 2, 3))  # type: ignore[assignment]
        self._last = now
        msg = self._Odometry()
        msg.header.stamp = tp.stamp_from_ns(t_ns)
        msg.header.frame_id = tp.PROFILE_FRAME
        msg.child_frame_id = tp.TOP_FRAME
        msg.pose.pose.position.x = now[1]
        msg.pose.pose.position.y = now[2]
        msg.pose.pose.position.z = now[3]
        msg.pose.pose.orientation.w = 1.0
        msg.twist.twist.linear.x = rates[0]
        msg.twist.twist.linear.y = rates[1]
        msg.twist.twist.linear.z = rates[2]
        return msg


def attach(sim_node: Any) -> str:
    """Add ``platform/motion`` to a SimNode (before it starts); returns the resolved name."""
    mru = MotionReference(sim_node.params.output_period_s)
    resolved = sim_node.register_output(MOTION_TOPIC, MOTION_TYPE, tp.QOS_STREAM)

    def _produce(out: Any, t_ns: int, k: int) -> list[tuple[str, Any]]:
        return [(MOTION_TOPIC, mru.message(out, t_ns))]

    sim_node.add_producer(_produce)
    return resolved

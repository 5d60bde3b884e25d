"""A minimal controller node to copy: one sample in, one command out (docs/controllers.md).

    ros2 run drillstring_sim example_controller --ros-args -p speed_rad_s:=6.0

It commands the rotary speed from ``joint_states``: a proportional law that pulls the top-drive
speed to ``speed_rad_s`` with gain ``gain`` (``cmd = set + gain (set - measured)``). What it
shows is the wiring every controller needs against ``sim_node``:

- read the plant from a *stamped* output (``joint_states``: top_drive velocity / effort) with
  the sensor-data QoS; the header stamp is the simulation time of the sample;
- publish exactly one command per sample: with ``lockstep_wait_for:=[rotary_speed_cmd]`` the
  simulator steps one output period per command, so the loop is deterministic;
- offer a first command before any sample (the simulator waits for it in a synchronous
  lockstep), once the simulator subscribes;
- ``use_sim_time`` true (the simulator's /clock) for anything time-based in the node;
- refuse a parameter it does not have (a typo such as ``-p gian:=0.5``) with one line and exit
  code 2, as ``sim_node`` and the reference controllers do, instead of running with a default.
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from drillstring_sim.node.param_args import unknown_parameters


class ExampleController(Node):
    def __init__(self) -> None:
        super().__init__(
            "example_controller",
            parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
        )
        self.speed_rad_s = float(self.declare_parameter("speed_rad_s", 5.0).value)
        self.gain = float(self.declare_parameter("gain", 0.5).value)
        self.pub = self.create_publisher(Float64, "rotary_speed_cmd", qos_profile_sensor_data)
        self.create_subscription(
            JointState, "joint_states", self.on_sample, qos_profile_sensor_data
        )
        self.sampled = False
        # until the first sample comes; a wall-clock timer (sim time stands still until then)
        self.create_timer(
            0.5, self.offer_first_command, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def offer_first_command(self) -> None:
        if not self.sampled and self.pub.get_subscription_count() > 0:
            self.pub.publish(Float64(data=self.speed_rad_s))

    def on_sample(self, msg: JointState) -> None:
        self.sampled = True
        measured = msg.velocity[list(msg.name).index("top_drive")]
        command = self.speed_rad_s + self.gain * (self.speed_rad_s - measured)
        self.pub.publish(Float64(data=max(0.0, min(command, 25.0))))


def main(args: list[str] | None = None) -> int:
    argv = sys.argv if args is None else args
    rclpy.init(args=argv)
    node = ExampleController()
    unknown, _ = unknown_parameters(node, argv)  # given by name, not declared
    if unknown:
        print(f"example_controller: error: unknown parameter(s) {', '.join(unknown)}; "
              "known: speed_rad_s, gain", file=sys.stderr)  # fmt: skip
        node.destroy_node()
        rclpy.shutdown()
        return 2
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

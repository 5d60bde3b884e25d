"""My own controller: a PI law on the top-drive speed, against sim_node in lockstep.

    python3 my_controller.py --ros-args -p speed_rad_s:=6.0 -p gain:=0.5

What every controller of sim_node needs (docs/controllers.md, "Testing your own controller"):
a stamped sample in (``joint_states``, sensor-data QoS), exactly one command out per sample,
a first command offered before any sample, ``use_sim_time`` for anything time-based, and the
plant's limits respected (here its top-drive slew, read from the latched ``/sim/config``).
"""

import sys

import rclpy
import yaml
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String


class MyController(Node):
    def __init__(self) -> None:
        super().__init__(
            "my_controller",
            parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, True)],
        )
        self.speed = float(self.declare_parameter("speed_rad_s", 6.0).value)
        self.gain = float(self.declare_parameter("gain", 0.5).value)
        self.slew = None  # rad/s^2, the plant's, from /sim/config
        self.integral = 0.0
        self.last = None  # (stamp s, command)
        self.pub = self.create_publisher(Float64, "rotary_speed_cmd", qos_profile_sensor_data)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.create_subscription(String, "/sim/config", self.on_config, latched)
        self.create_subscription(
            JointState, "joint_states", self.on_sample, qos_profile_sensor_data
        )
        # a wall-clock timer: sim time stands still until the first period
        self.create_timer(0.5, self.offer_first, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def on_config(self, msg: String) -> None:
        config = yaml.safe_load(msg.data)["config"]
        self.slew = float(config["inputs"]["rotary_acceleration_limit_rad_s2"])

    def offer_first(self) -> None:
        if self.last is None and self.slew is not None and self.pub.get_subscription_count():
            self.pub.publish(Float64(data=0.0))  # the top drive is at rest at the start

    def on_sample(self, msg: JointState) -> None:
        if self.slew is None:
            return
        t = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        measured = msg.velocity[list(msg.name).index("top_drive")]
        last_t, last_cmd = self.last if self.last is not None else (t, measured)
        dt = t - last_t
        error = self.speed - measured
        target = self.speed + self.gain * error + self.integral
        step = self.slew * dt  # never ask more of the top drive than it can do
        command = min(max(target, last_cmd - step, 0.0), last_cmd + step)
        if command == target:  # integrate only while not limited (no wind-up on the ramp)
            self.integral += 0.2 * error * dt
        self.last = (t, command)
        self.pub.publish(Float64(data=command))


def main() -> int:
    rclpy.init(args=sys.argv)
    node = MyController()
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

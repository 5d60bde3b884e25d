"""Launch ``sim_node`` of drillstring_sim with a reference controller closing the loop.

    ros2 launch drillstring_sim hil.launch.py controller:=softtorque|ahc|both|autodriller
        [config_file:=F] [clock_mode:=lockstep|real_time] [namespace:=NS] [bag_dir:=DIR]
    ros2 launch drillstring_sim hil.launch.py controller:=autodriller+ahc+softtorque
    ros2 launch drillstring_sim hil.launch.py --show-args

``controller`` is one reference controller or several joined by ``+`` (``both`` is
``softtorque+ahc``). The auto-driller needs a configuration with the drawworks on
(``drawworks.enabled: true``, and a penetration law to drill ahead): without it, it says so and
exits.

``clock_mode`` lockstep (the default here) makes sim_node wait, every output period, for the
controller's command (``lockstep_wait_for``): a deterministic loop. real_time paces the model
on the wall clock and the controller runs alongside it. The controllers tune themselves from
the latched ``/sim/config`` (docs/controllers.md); ``drillstring-sim hil`` runs the same loop
with a baseline run and KPIs.
"""

from __future__ import annotations

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "drillstring_sim"

# controller name -> (executable, command topic)
CONTROLLERS = {
    "softtorque": ("softtorque_node", "rotary_speed_cmd"),
    "ahc": ("ahc_node", "compensator/force_cmd"),
    "autodriller": ("autodriller_node", "drawworks/block_velocity_cmd"),
}
ALIASES = {"both": "softtorque+ahc"}

ARGUMENTS = (
    (
        "controller",
        "softtorque",
        "softtorque | ahc | autodriller, or several joined by + (both = softtorque+ahc)",
    ),
    ("config_file", "", "simulation config YAML; empty: the embedded default case"),
    ("clock_mode", "lockstep", "lockstep (waits for the controller) | real_time"),
    ("namespace", "", "ROS namespace of every node; empty: none"),
    ("bag_dir", "bags", "folder under which sim_node records its bag"),
)


def controllers(choice: str) -> list[tuple[str, str]]:
    """(executable, command topic) of each controller a ``controller`` argument names."""
    names = [n.strip() for n in ALIASES.get(choice, choice).split("+")]
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown or not names:
        raise ValueError(
            f"launch argument 'controller': {choice!r}: {', '.join(unknown) or 'empty'} is not "
            f"one of {list(CONTROLLERS)} (join several with +, or {list(ALIASES)})"
        )
    if len(set(names)) != len(names):
        raise ValueError(f"launch argument 'controller': {choice!r} names one twice")
    return [CONTROLLERS[n] for n in names]


def _nodes(context: LaunchContext) -> list[Node]:
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    chosen = controllers(arg("controller"))
    mode = arg("clock_mode")
    if mode not in ("lockstep", "real_time"):
        raise ValueError(f"launch argument 'clock_mode': {mode!r} is not lockstep or real_time")
    sim_params: dict[str, object] = {"clock_mode": mode, "bag_dir": arg("bag_dir")}
    if arg("config_file"):
        sim_params["config_file"] = arg("config_file")
    if mode == "lockstep":
        sim_params["lockstep_wait_for"] = [topic for _, topic in chosen]
    nodes = [
        Node(
            package=PACKAGE,
            executable=executable,
            name=executable,
            namespace=arg("namespace"),
            output="screen",
            emulate_tty=True,
        )
        for executable, _ in chosen
    ]
    nodes.append(
        Node(
            package=PACKAGE,
            executable="sim_node",
            name="sim_node",
            namespace=arg("namespace"),
            parameters=[sim_params],
            output="screen",
            emulate_tty=True,
        )
    )
    return nodes


def generate_launch_description() -> LaunchDescription:
    """The launch arguments, the controller node(s) and sim_node."""
    return LaunchDescription(
        [
            *(
                DeclareLaunchArgument(name, default_value=default, description=description)
                for name, default, description in ARGUMENTS
            ),
            OpaqueFunction(function=_nodes),
        ]
    )

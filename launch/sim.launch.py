"""Launch ``sim_node`` of drillstring_sim.

    ros2 launch drillstring_sim sim.launch.py [config_file:=F] [params_file:=P] [namespace:=NS]
        [clock_mode:=real_time|lockstep|fast] [record:=true|false] [bag_dir:=DIR]
    ros2 launch drillstring_sim sim.launch.py --show-args

The node reads the params file first (default: the installed ``config/sim_node.params.yaml``,
every parameter at its default), then the arguments given here, which take precedence. An
argument left empty is not passed at all: the params file's value (or the node's default)
holds. ``clock_mode`` needs a node that declares it (issue 7, clock modes).
"""

from __future__ import annotations

from launch import LaunchContext, LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = "drillstring_sim"

ARGUMENTS = (
    (
        "config_file",
        "",
        "simulation config YAML (drillstring_sim config); empty: the embedded default case",
    ),
    (
        "params_file",
        PathJoinSubstitution([FindPackageShare(PACKAGE), "config", "sim_node.params.yaml"]),
        "ROS 2 params file of sim_node (default: the installed one, all defaults)",
    ),
    ("namespace", "", "ROS namespace of the node and its topics (e.g. rig1); empty: none"),
    (
        "clock_mode",
        "",
        "real_time | lockstep | fast; empty: the node's default (real_time)",
    ),
    (
        "record",
        "",
        "record every input and output to an MCAP bag: true | false; empty: the params file's "
        "(default true)",
    ),
    (
        "bag_dir",
        "",
        "folder under which each session's bag folder is created; empty: the params file's "
        "(default bags, relative to the working directory)",
    ),
)


def _bool(name: str, text: str) -> bool:
    value = text.strip().lower()
    if value not in ("true", "false"):
        raise ValueError(f"launch argument {name!r}: {text!r} is not true or false")
    return value == "true"


def _node(context: LaunchContext) -> list[Node]:
    """The node, with parameters built from the evaluated arguments (typed, not YAML-guessed)."""

    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    overrides: dict[str, object] = {
        name: arg(name) for name in ("config_file", "clock_mode", "bag_dir") if arg(name)
    }
    if arg("record"):
        overrides["record"] = _bool("record", arg("record"))
    params: list[object] = [arg("params_file")] if arg("params_file") else []
    return [
        Node(
            package=PACKAGE,
            executable="sim_node",
            name="sim_node",
            namespace=arg("namespace"),
            parameters=[*params, overrides],
            output="screen",
            emulate_tty=True,
        )
    ]


def generate_launch_description() -> LaunchDescription:
    """The launch arguments and the node."""
    return LaunchDescription(
        [
            *(
                DeclareLaunchArgument(name, default_value=default, description=description)
                for name, default, description in ARGUMENTS
            ),
            OpaqueFunction(function=_node),
        ]
    )

"""Launch ``sim_node`` of drillstring_sim.

    ros2 launch drillstring_sim sim.launch.py [config_file:=F] [params_file:=P] [namespace:=NS]
        [clock_mode:=real_time|lockstep|fast] [record:=true|false] [bag_dir:=DIR]
        [frame_prefix:=auto|none|PREFIX] [clock:=publish|follow|own_domain] [domain_id:=N]
    ros2 launch drillstring_sim sim.launch.py --show-args

Two rigs on one domain (docs/ros_interface.md "Several rigs on one domain"): each in its own
namespace (topics, services, parameters, bag), with its frames prefixed (``frame_prefix`` auto:
``<namespace>/``), and one of them publishing /clock::

    ros2 launch drillstring_sim sim.launch.py namespace:=rig1 config_file:=a.yaml
    ros2 launch drillstring_sim sim.launch.py namespace:=rig2 config_file:=b.yaml clock:=follow

or each on a domain of its own (``clock:=own_domain domain_id:=N``).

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
    (
        "frame_prefix",
        "auto",
        "before every TF frame id of the node (world stays shared): auto = '<namespace>/' "
        "with a namespace, none without; none; or the prefix itself (e.g. rig1/)",
    ),
    (
        "clock",
        "publish",
        "publish: the node publishes /clock (the one simulator of its domain); follow: it "
        "does not (another simulator of the domain does; both in real time); own_domain: the "
        "node runs on DDS domain domain_id, apart, and publishes /clock there",
    ),
    ("domain_id", "", "with clock:=own_domain: the node's ROS_DOMAIN_ID"),
)
CLOCK_CHOICES = ("publish", "follow", "own_domain")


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
    prefix = arg("frame_prefix").strip()
    namespace = arg("namespace").strip("/")
    if prefix == "auto":
        prefix = f"{namespace}/" if namespace else ""
    elif prefix == "none":
        prefix = ""
    if prefix:
        overrides["frame_prefix"] = prefix
    clock = arg("clock")
    if clock not in CLOCK_CHOICES:
        raise ValueError(f"launch argument 'clock': {clock!r} is not one of {CLOCK_CHOICES}")
    env: dict[str, str] = {}
    if clock == "follow":
        overrides["publish_clock"] = False
    elif clock == "own_domain":
        domain = arg("domain_id").strip()
        if not domain.isdigit() or int(domain) > 232:
            raise ValueError(
                f"launch argument 'domain_id': {domain!r}; clock:=own_domain needs "
                "domain_id:=N, N in 0..232"
            )
        env["ROS_DOMAIN_ID"] = domain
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
            additional_env=env or None,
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

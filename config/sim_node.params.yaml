# Parameters of sim_node, with their defaults: a ROS 2 params file.
# Generated from drillstring_sim/node/params.py (PARAM_SPECS) by
#   python -m drillstring_sim.node.params --yaml > config/sim_node.params.yaml
# (make docs); edit the specs, not this file (a test checks that the two agree).
# Use: ros2 run drillstring_sim sim_node --ros-args --params-file sim_node.params.yaml
#      ros2 launch drillstring_sim sim.launch.py params_file:=my.params.yaml
# The section /**/sim_node applies to a node named sim_node in any namespace.
/**/sim_node:
  ros__parameters:
    # Path of the simulation config YAML; '' = the embedded default config. Allowed: a string.
    config_file: ''

    # Config overrides, each 'dotted.key=value' (YAML value), applied after the file. Allowed: a
    # list of strings 'dotted.key=value'.
    # overrides: [...]  (default: []; rcl cannot read an empty list)

    # Output rate in Hz; the model's output period numerics.output_period_s is set to
    # 1/publish_rate_hz. Allowed: a number in [0.1, 1000].
    publish_rate_hz: 100.0

    # Rate in Hz of seawater/lateral_profile (nav_msgs/Path); at most publish_rate_hz. Allowed: a
    # number in [0.01, 1000].
    profile_rate_hz: 10.0

    # true: paced to the wall clock (times time_scale); false: as fast as possible, sim time
    # published on /clock. Allowed: true or false.
    real_time: true

    # Simulated seconds per wall-clock second when real_time is true (1 = real time). Allowed: a
    # number in [0.01, 100].
    time_scale: 1.0

    # Folder under which each session's bag folder <timestamp>/ is created. Allowed: a string.
    bag_dir: bags

    # Record every input and output message to an MCAP bag (rosbag2 layout). Allowed: true or false.
    record: true

    # An input with no message for longer than this (s), after its first, is stale: its last value
    # is held and /diagnostics warns. Allowed: a number in [0.01, 3600].
    stale_timeout_s: 1.0

    # Simulated time (s) after which the node finalises the bag and exits; 0 = run until
    # SIGINT/SIGTERM. Allowed: a number in [0, 1e+07].
    duration_s: 0.0

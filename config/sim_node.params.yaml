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

    # Also publish sim/state (std_msgs/Float64MultiArray, fields named in its layout label): every
    # scalar output of the period and its stamp in one message, every output period (up to 1 kHz).
    # Allowed: true or false.
    compact_state: false

    # Rate in Hz of the per-quantity output topics (wob, bit/speed, ..., joint_states, the wrenches,
    # sim/applied_inputs); 0 = every output period (publish_rate_hz); at most publish_rate_hz.
    # Allowed: a number in [0, 1000].
    topics_rate_hz: 0.0

    # With topics_rate_hz below publish_rate_hz: spread the per-quantity topics over the periods
    # between two of their samples (topic i of n in the periods k with k mod N = floor(i N / n), N =
    # publish_rate_hz / topics_rate_hz) instead of publishing all of them in one period; each topic
    # keeps its rate, each message the stamp and values of its own period. At 1 kHz with the topics
    # at 100 Hz the 17 publications no longer overrun one period. Allowed: true or false.
    topics_spread: false

    # Rate in Hz of string/markers and /tf (the 3-D view; building the markers costs milliseconds);
    # 0 = profile_rate_hz; at most publish_rate_hz. Allowed: a number in [0, 1000].
    markers_rate_hz: 0.0

    # clock_mode real_time: 'deadline' publishes a period's outputs when the wall clock reaches
    # their stamp (one period after they are computed: steady publish times, none early); 'computed'
    # publishes them as soon as they are computed (one period less command-to-effect latency, up to
    # one period before their stamp, more jitter). Allowed: one of deadline, computed.
    publish_at: deadline

    # Real-time priority (SCHED_FIFO, 1-99) of the stepping thread, as ros2_control's
    # thread_priority; 0 = the normal scheduler. Needs CAP_SYS_NICE or an rtprio limit (else a
    # warning and the normal scheduler). Steadier publish times on a busy machine
    # (docs/ros_interface.md, High rates). Allowed: an integer in [0, 99].
    thread_priority: 0

    # real_time: paced to the wall clock (times time_scale), sim epoch = wall time at start;
    # lockstep: advances only on ~/step or, with lockstep_wait_for, when every listed input has
    # delivered; fast: as fast as possible. /clock is published in every mode. Allowed: one of
    # real_time, lockstep, fast.
    clock_mode: real_time

    # Deprecated alias of clock_mode (true = real_time, false = fast), honoured only when given and
    # clock_mode is not. Allowed: true or false.
    # real_time: true  (deprecated)

    # Simulated seconds per wall-clock second in clock_mode real_time (1 = real time). Allowed: a
    # number in [0.01, 100].
    time_scale: 1.0

    # Output periods advanced by one ~/step call, or after each complete set of lockstep_wait_for
    # inputs. Allowed: an integer in [1, 1e+06].
    lockstep_periods: 1

    # Synchronous lockstep: input topics (table names, e.g. rotary_speed_cmd) that must each deliver
    # a new message before the next lockstep_periods periods; [] = step only on ~/step. Allowed: a
    # list of input topics from platform/heave, platform/drift, rotary_speed_cmd,
    # compensator/force_cmd, drawworks/block_velocity_cmd.
    # lockstep_wait_for: [...]  (default: []; rcl cannot read an empty list)

    # Synchronous lockstep: longest wait (s) for the listed inputs; then the periods are stepped
    # with the inputs held and the timeout is reported on /diagnostics. Allowed: a number in [0.001,
    # 3600].
    lockstep_timeout_s: 5.0

    # Folder under which each session's bag folder <timestamp>/ is created. Allowed: a string.
    bag_dir: bags

    # Activate at start: step at once. false: configure and stay inactive (paused: /clock at the
    # initial sim time, nothing stepped, subscribers can match) until `ros2 lifecycle set /sim_node
    # activate`, ~/pause false or ~/step. Allowed: true or false.
    autostart: true

    # Record every input and output message to an MCAP bag (rosbag2 layout). Allowed: true or false.
    record: true

    # Put before every TF frame id the node names (sea_level, rig_floor, bit), as
    # robot_state_publisher's frame_prefix: e.g. 'rig1/' for one of several rigs in a TF tree;
    # 'world', the fixed frame they share, is never prefixed. Letters, digits, '_' and '/', not
    # starting with '/'. Allowed: a string.
    frame_prefix: ''

    # Publish /clock. false: another simulator of the domain publishes it (one /clock per domain, as
    # ROS expects) and its controllers follow that clock; run this node in real time x1 then, so
    # that its sim time follows the wall clock like the other's (the node warns at start otherwise).
    # Allowed: true or false.
    publish_clock: true

    # An input with no message for longer than this (s), after its first, is stale: its last value
    # is held and /diagnostics warns. Allowed: a number in [0.01, 3600].
    stale_timeout_s: 1.0

    # Simulated time (s) after which the node finalises the bag and exits; 0 = run until
    # SIGINT/SIGTERM. Allowed: a number in [0, 1e+07].
    duration_s: 0.0

    # Wall seconds between two one-line status logs (sim time, clock mode, real-time factor, WOB,
    # bit speed, hook load, stroke, stick fraction); 0 = off. Allowed: a number in [0, 86400].
    status_period_s: 10.0

    # What the node does when the model cannot step (a SolverError that survived every re-solve):
    # 'pause' (log and report the error, restore the last ~/snapshot or the initial state, pause;
    # ~/pause false or ~/step goes on) or 'exit' (exit with code 1). Allowed: one of pause, exit.
    on_solver_error: pause

    # What the node does when the bag cannot be written (disk full, I/O error): 'stop' (finalise the
    # bag and exit with code 3) or 'continue' (finalise the bag, keep simulating unrecorded, exit
    # with code 3 at the end). Allowed: one of stop, continue.
    on_record_error: stop

    # Free space (MiB) the bag folder's file system needs for recording to start; recording stops
    # cleanly when less than a quarter of it is left. Allowed: a number in [0, 1e+06].
    record_min_free_mb: 64.0

# Controller sweep: SoftTorque's impedance Z = impedance_factor x zeta against the heave
# amplitude (4 x 3 = 12 controlled cases + 3 baselines), on the scenario softtorque_only_s3_3
# (the Section 3.3 case, 120 s, KPIs from 64 s; SoftTorque alone, no AHC), at 50 m elements
# instead of the scenario's 20 m, so that the map costs minutes on a shared 2-core machine
# (delete the `set` line for the scenario's mesh).
# docs/controllers.md explains why impedance control yields to the heave-forced torque of this
# case and cures the torsional limit cycle without heave: this map shows both, per amplitude.
# The cases run in process (drillstring_sim.closedloop): the commands and outputs of the ROS
# lockstep of `drillstring-sim hil` at model speed.
#   drillstring-sim sweep config/sweeps/softtorque_impedance_heave.yaml --out sweeps/st --report
description: SoftTorque impedance factor x heave amplitude (softtorque_only_s3_3)
scenario: ../scenarios/softtorque_only_s3_3.yaml
baseline: true                     # one case without the controller per heave amplitude
set:
  numerics.element_length_m: 50.0
grid:
  controllers.softtorque_node.impedance_factor: [0.5, 1.0, 2.0, 3.0]    # Z / zeta; 1 = matched
  platform.heave.amplitude_m: [0.0, 0.75, 1.5]                         # m; 0.5 = Section 3.3
report:
  metrics:
    - kpis.stick_fraction
    - kpis.stick_slip_severity
    - kpis.bit_speed_max_over_setpoint
    - kpis.surface_torque_max_nm

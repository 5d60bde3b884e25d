# Controller sweep: SoftTorque's impedance Z = impedance_factor x zeta against the heave
# amplitude (4 x 4 = 16 controlled cases + 4 baselines), on the scenario softtorque_only_s3_3
# (the Section 3.3 case, 20 m elements, 120 s, KPIs from 64 s; SoftTorque alone, no AHC).
# docs/controllers.md explains why impedance control yields to the heave-forced torque of this
# case and cures the torsional limit cycle without heave: this map shows both, per amplitude.
# The cases run in process (drillstring_sim.closedloop): the commands and outputs of the ROS
# lockstep of `drillstring-sim hil` at model speed.
#   drillstring-sim sweep config/sweeps/softtorque_impedance_heave.yaml --out sweeps/st --report
description: SoftTorque impedance factor x heave amplitude (softtorque_only_s3_3)
scenario: ../scenarios/softtorque_only_s3_3.yaml
baseline: true                     # one case without the controller per heave amplitude
grid:
  controllers.softtorque_node.impedance_factor: [0.5, 1.0, 2.0, 3.0]    # Z / zeta; 1 = matched
  platform.heave.amplitude_m: [0.0, 0.5, 1.0, 1.5]                     # m; 0.5 = Section 3.3
report:
  metrics:
    - kpis.stick_fraction
    - kpis.stick_slip_severity
    - kpis.bit_speed_max_over_rotary
    - kpis.surface_torque_max_nm

# Sweep: SoftTorque alone on the default case with its heave, over the impedance and the
# torque-mean time (docs/controllers.md, "Why the Section 3.3 case needs the AHC as well").
name: softtorque_only_s3_3_impedance
description: >
  SoftTorque alone on the default Section 3.3 case (0.5 m heave at 11.2 s): does any impedance
  Z = 0.7-3 zeta with a torque mean of 0.5-2 first-mode periods cure the heave-forced
  stick-slip? One baseline, one controlled run per grid point. Run with
  `drillstring-sim hil config/scenarios/sweeps/softtorque_only_s3_3_impedance.yaml --out DIR
  --write-docs` (15 lockstep runs of 120 s: about half an hour on two cores).
case: null
overrides: [numerics.element_length_m=20]    # the mesh of softtorque_only_s3_3
duration_s: 120.0
analysis_start_s: 64.0
controllers:
  - node: softtorque_node
gains: automatic from /sim/config, as softtorque_kn, with the grid's impedance_factor and mean_periods
grid:
  softtorque_node.impedance_factor: [0.7, 1.0, 1.5, 2.0, 3.0]
  softtorque_node.mean_periods: [0.5, 1.0, 2.0]
targets:
  stick_fraction_max: 0.02

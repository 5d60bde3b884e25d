# Diagnostic HIL scenario: SoftTorque alone on the default Section 3.3 case (see softtorque_s3_3).
name: softtorque_only_s3_3
description: >
  SoftTorque alone on the default case (0.5 m heave at 11.2 s): shows that torsional impedance
  control does not cure the heave-forced stick-slip of this case (docs/controllers.md), which is
  why softtorque_s3_3 adds the AHC.
case: null
overrides: [numerics.element_length_m=20]
duration_s: 120.0
analysis_start_s: 64.0
controllers:
  - node: softtorque_node
gains: automatic from /sim/config, as softtorque_kn
targets:                                     # diagnostic: only what SoftTorque must always do
  speed_tracking_max: 0.02
  stable: true

# Diagnostic HIL scenario: the default Section 3.3 case with the heave off, SoftTorque alone.
name: softtorque_s3_3_no_heave
description: >
  The default case with the heave switched off (platform.heave.amplitude_m = 0), SoftTorque
  alone: with the heave-induced WOB modulation gone, what remains is the start-up stick-slip
  limit cycle; this run tells whether impedance control removes it (docs/controllers.md).
case: null
overrides: [numerics.element_length_m=20, platform.heave.amplitude_m=0.0]
duration_s: 120.0
analysis_start_s: 60.0
controllers:
  - node: softtorque_node
gains: automatic from /sim/config, as softtorque_kn
targets:                                     # diagnostic: only what SoftTorque must always do
  speed_tracking_max: 0.02
  stable: true

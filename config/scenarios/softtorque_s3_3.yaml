# HIL scenario: stick-slip mitigation on the default Section 3.3 case (0.5 m heave).
name: softtorque_s3_3
description: >
  Stick-slip mitigation on the default case (paper Section 3.3: 5 rad/s, 80 kN WOB, 0.5 m heave
  at 11.2 s, slow drift). Its stick-slip is forced by the heave: the passive compensator passes
  the heave to the bit as a WOB oscillation (60-93 kN at 0.089 Hz), which the velocity-weakening
  bit friction turns into torque forcing below the first torsional mode; torsional impedance
  control yields to that forcing instead of rejecting it, so SoftTorque alone does not cure it
  (docs/controllers.md). The controlled run therefore closes both loops: ahc_node holds the WOB
  and softtorque_node damps the torsional mode. Target: stick_fraction <= 0.02 and
  stick_slip_severity -70 % or better at the same mean speed, no bounce, the stroke within its
  limits, a stable loop.
case: null                                   # config/default.yaml (the embedded default)
overrides: [numerics.element_length_m=20]    # coarse mesh
duration_s: 120.0
analysis_start_s: 64.0                       # the last 5 heave periods
controllers:
  - node: softtorque_node
  - node: ahc_node
gains: >
  automatic from the latched /sim/config: SoftTorque as in softtorque_kn (Z = zeta of the top
  pipe, torque mean over one first-mode period); AHC feed-forward = the compensator's nameplate
  gas stiffness k_T = A^2 P0 a / V0 and damper B |v|^alpha (eq A25), position PI
  k_p = k_T, integral time 5 heave periods, stroke guard 3 k_T within 0.25 m of the stops;
  every actuator limit the plant's (config inputs).
targets:
  stick_fraction_max: 0.02
  severity_reduction_min: 0.70
  speed_tracking_max: 0.02
  bounce_events_max: 0
  stroke_within_limits: true
  stable: true

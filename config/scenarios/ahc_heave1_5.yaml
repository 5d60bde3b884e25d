# HIL scenario: active heave compensation at 1.5 m heave (paper Section 3.5).
name: ahc_heave1_5
description: >
  Active heave compensation on the Section 3.5 case with 1.5 m heave at 11.2 s. Baseline: the
  passive gas-spring compensator alone, which passes the heave to the bit as a WOB oscillation.
  Controlled: ahc_node commands compensator/force_cmd from the MRU heave and heave rate
  (platform/motion), the stroke and the hook load (joint_states). Target: the WOB component at
  the heave frequency -60 % or better, no bit bounce, the stroke within its limits.
case: ../cases/s3_5_heave1_5.yaml
overrides: [numerics.element_length_m=20]    # coarse mesh
duration_s: 120.0
analysis_start_s: 52.8                       # the last 6 heave periods
controllers:
  - node: ahc_node
gains: >
  automatic from the latched /sim/config (control/tuning.py, control/ahc.py): feed-forward from
  the compensator's nameplate (k_T = A^2 P0 a / V0, damper B |v|^alpha, eq A25) with gain 1;
  earth-frame position PI k_p = k_T, integral time 5 heave periods; stroke guard 3 k_T within
  0.25 m of the stroke limits; force and force-rate limits the plant's (inputs: 500 kN,
  1 MN/s). The ideal MRU and the plant's own nameplate: the best case (ahc_heave1_5_mismatch
  is the robustness test).
targets:
  wob_heave_reduction_min: 0.60
  bounce_events_max: 0
  stroke_within_limits: true
  stable: true

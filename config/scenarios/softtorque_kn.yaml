# HIL scenario: SoftTorque on the Kyllingstad & Nessjoen string (paper Section 2.8, Table 1).
name: softtorque_kn
description: >
  Stick-slip mitigation at the top drive on the Kyllingstad & Nessjoen (2009) validation string
  (paper Table 1, 9.42 rad/s). Baseline: the stiff speed-controlled top drive of the case, which
  stick-slips. Controlled: softtorque_node commands rotary_speed_cmd from the top-drive speed and
  the surface torque (joint_states). Target: stick_fraction <= 0.02 and stick_slip_severity
  -70 % or better against the baseline (at the same mean speed: the mean top-drive speed within
  2 % of the set-point), a stable loop.
case: ../cases/s2_8_kyllingstad.yaml
overrides: [numerics.element_length_m=50]   # coarse mesh: 1.4 x real time on one core
duration_s: 120.0
analysis_start_s: 60.0                       # after the start-up transient
controllers:
  - node: softtorque_node
gains: >
  automatic from the latched /sim/config (control/tuning.py): Z = impedance_factor (1.0) x the
  characteristic torsional impedance zeta = J sqrt(G rho) of the top pipe; torque-mean time
  constant = 1 first-mode period (pendulum estimate); set-point integral 1 / that time; torque
  filter corner 10 x the first-mode frequency; speed and acceleration limits the plant's
  (inputs.rotary_speed_limit_rad_s, inputs.rotary_acceleration_limit_rad_s2 = 3 rad/s^2);
  stiff start, engaged after the first breakaway swing.
targets:
  stick_fraction_max: 0.02
  severity_reduction_min: 0.70
  speed_tracking_max: 0.02
  stable: true

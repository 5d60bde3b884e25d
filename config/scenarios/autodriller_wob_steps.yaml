# HIL scenario: the auto-driller's WOB mode, set-point steps 60 -> 90 -> 120 kN, no heave.
name: autodriller_wob_steps
description: >
  The auto-driller on the default Section 3.3 string drilling ahead (detournay cutting law,
  drawworks on), the platform still (no heave, no drift), the passive compensator in line.
  autodriller_node picks up off bottom, tares the hook load, sets down, then holds the WOB
  set-point: 60 kN until 350 s, 90 kN until 550 s, 120 kN to the end. Baseline: sim_node
  alone, the block held where it starts, the bit drilling off. Targets (issue 19): each step
  settles within 5 % of the set-point, overshoot < 10 %, the mean WOB over the last half of
  each step within 2 %.
case: null                                   # config/default.yaml: Table 4 string, 5 rad/s
overrides:
  - numerics.element_length_m=20             # coarse mesh
  - platform.heave.amplitude_m=0.0           # no heave
  - platform.drift.amplitude_m=0.0           # no slow drift
  - bit_rock.penetration.model=detournay     # drilling ahead (S = 50 MPa, W_f = 0)
  - drawworks.enabled=true
  - drawworks.initial_position_m=24.0        # room to pick up off bottom on the gas spring
duration_s: 750.0
analysis_start_s: 350.0                      # the 90 and 120 kN steps
controllers:
  - node: autodriller_node
    parameters:
      wob_schedule_t_s: [0.0, 350.0, 550.0]
      wob_schedule_n: [60000.0, 90000.0, 120000.0]
gains: >
  automatic from the latched /sim/config (control/tuning.py, control/autodriller.py): the
  hoisting stiffness k_h = string (1 / sum L / EA) in series with the gas spring k_T; the
  measurements averaged over T_avg = the first torsional (stick-slip) period; WOB PI with
  w_n = 2 pi / (10 T_avg), zeta = 1, k_p = 2 zeta w_n / k_h, k_i = w_n^2 / k_h, set-point
  weight 0.5; feed ceiling 0.1 m/s, acceleration 0.05 m/s^2 (within the drawworks' limits).
targets:                                     # issue 19's targets for an auto-driller, no heave
  wob_overshoot_pct_max: 10.0                # overshoot < 10 % of the set-point, every step
  wob_settling_s_max: 100.0                  # within +/-5 % by half a 200 s step (the 2 %
                                             # mean below is over the second half; the PI's
                                             # design, w_n = 0.098 rad/s and b = 0.5, settles
                                             # in 3 / w_n + T_avg = 37 s)
  wob_step_mean_error_pct_max: 2.0           # mean WOB over each step's second half within 2 %
  bounce_events_max: 0                       # the bit never leaves bottom while drilling
  stable: true

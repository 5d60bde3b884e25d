# HIL scenario: the auto-driller with active heave compensation under 1.5 m heave.
name: autodriller_heave
description: >
  Drilling ahead under 1.5 m heave at 11.2 s (paper Section 3.5 case: slow drift SL = 15 m,
  TL = 80 s), the passive compensator in line (stroke limits +/-3.8 m), ahc_node holding the
  top still in the earth frame and autodriller_node feeding the block to hold 80 kN (the
  heave-averaged WOB: measurements averaged over one heave period). Baseline: the passive
  compensator alone with the block held: the WOB drills off and swings with the heave.
  Targets (issue 19): mean WOB within 3 % of the set-point, no bit bounce, the stroke inside
  its limits.
case: ../cases/s3_5_heave1_5.yaml
overrides:
  - numerics.element_length_m=20
  - bit_rock.penetration.model=detournay
  - drawworks.enabled=true
  - drawworks.initial_position_m=24.0
duration_s: 720.0
analysis_start_s: 400.0                      # four drift periods (TL = 80 s)
controllers:
  - node: ahc_node
  - node: autodriller_node
    parameters:
      wob_setpoint_n: 80000.0
      compensator_stiffness_factor: 2.0      # the AHC's position loop k_p = k_T adds to k_T
      bandwidth_periods: 5.0                 # w_n = 2 pi / (5 x 11.2 s): follows the drift
gains: >
  automatic from /sim/config: AHC as in ahc_heave1_5; auto-driller as in
  autodriller_wob_steps with T_avg = the heave period (11.2 s, the heave-averaged WOB), the
  compensator stiffness seen by the WOB loop 2 k_T (gas spring + the AHC's position stiffness
  k_p = k_T) and a natural period of 5 averaging windows (56 s, against 64 s without heave):
  fast enough to follow the 80 s drift's WOB swing, which 10 windows (112 s) amplified.
targets:                                     # issue 19's targets under 1.5 m heave
  wob_mean_error_pct_max: 3.0                # mean WOB within 3 % of the set-point (the AHC
                                             # alone drifts 17 %)
  bounce_events_max: 0                       # no bit bounce
  stroke_within_limits: true                 # the compensator's stroke inside +/-3.8 m
  stable: true

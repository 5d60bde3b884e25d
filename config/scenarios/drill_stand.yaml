# HIL scenario: drill one stand under heave with all three controllers, in real time.
name: drill_stand
description: >
  Drill a whole stand (the block from 25 m down to the lower end of its travel) on the
  default case (Section 3.3: 0.5 m heave at 11.2 s, slow drift), default mesh, with the
  auto-driller (100 kN), the AHC and SoftTorque closing their loops. Run it with --real-time:
  the model paced on the wall clock, the controllers alongside. Target (issue 19): the whole
  stand in one live session without a solver error, keeping real time (RTF 1, no late
  periods). Baseline: the block held, the bit drilling off.
case: null
overrides:
  - bit_rock.penetration.model=detournay
  - drawworks.enabled=true
  - drawworks.initial_position_m=25.0
  - top_drive.rotary_speed_rad_s=8.0
duration_s: 2100.0
analysis_start_s: 400.0
controllers:
  - node: softtorque_node
    parameters: {accel_max_rad_s2: 50.0}
  - node: ahc_node
  - node: autodriller_node
    parameters:
      wob_setpoint_n: 100000.0
      compensator_stiffness_factor: 2.0
      bandwidth_periods: 5.0
gains: automatic from /sim/config, as softtorque_s3_3 and autodriller_heave
targets:                                     # issue 19: the whole stand, under heave
  block_travel_total_min_m: 24.5             # the stand: the block from 25 m to the auto-
                                             # driller's end margin 0.25 m above the lower end
                                             # (24.75 m), to within 1 %
  bounce_events_max: 0                       # no bit bounce under the AHC
  stroke_within_limits: true
  stable: true                               # all three loops together (real time: the
                                             # pacing table of a --real-time run)

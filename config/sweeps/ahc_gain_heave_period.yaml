# Controller sweep: the AHC's feed-forward gain g_ff against the heave period (3 x 3 = 9
# controlled cases + 3 baselines), on the scenario ahc_heave1_5 (the Section 3.5 case with
# 1.5 m heave, 120 s, KPIs from 52.8 s), at 50 m elements instead of the scenario's 20 m, so
# that the map costs minutes on a shared 2-core machine (delete the `set` line for the
# scenario's mesh). g_ff = 0 leaves the earth-frame
# position PI and the stroke guard alone; 1 cancels the heave-induced passive force with the
# compensator's nameplate (control/ahc.py). The PI's integral time follows the period (5 heave
# periods), as the AHC tunes itself from /sim/config.
# The cases run in process (drillstring_sim.closedloop): the commands and outputs of the ROS
# lockstep of `drillstring-sim hil` at model speed.
#   drillstring-sim sweep config/sweeps/ahc_gain_heave_period.yaml --out sweeps/ahc --report
description: AHC feed-forward gain x heave period (ahc_heave1_5)
scenario: ../scenarios/ahc_heave1_5.yaml
baseline: true                     # one case without the AHC per heave period
set:
  numerics.element_length_m: 50.0
grid:
  controllers.ahc_node.feedforward_gain: [0.0, 0.5, 1.0]
  platform.heave.period_s: [8.2, 11.2, 14.2]                        # s; 11.2 = the case's
report:
  metrics:
    - kpis.wob_heave_amplitude_n
    - kpis.wob_std_n
    - kpis.stroke_range_m
    - kpis.bounce_events

# HIL scenario: active heave compensation when the plant is not the controller's model.
name: ahc_heave1_5_mismatch
description: >
  Robustness of the active heave compensation of ahc_heave1_5 (Section 3.5 case, 1.5 m heave at
  11.2 s) to a plant that is not the controller's model. In every variant the MRU reports the
  heave with 1 cm of white noise and 50 ms of delay (sensors.*, measurements.py), and the
  controller tunes from a nameplate that is off: the gas-spring stiffness k_T = A^2 P0 a / V0
  by +-20 % (through the pre-charge pressure P0) and the damper coefficient B by +-30 %, in the
  four corners; a fifth variant has the sensor errors with the right nameplate. One passive
  baseline for all. Target in every variant: the WOB component at the heave frequency -50 % or
  better, no bit bounce, the stroke within its limits, a stable loop.
case: ../cases/s3_5_heave1_5.yaml
overrides: [numerics.element_length_m=20]    # the mesh of ahc_heave1_5
duration_s: 120.0
analysis_start_s: 52.8                       # the last 6 heave periods
controllers:
  - node: ahc_node
gains: >
  automatic from the latched /sim/config as ahc_heave1_5, with the nameplate factors of each
  variant applied first (ahc_node nameplate_factors): the feed-forward's k_T and B are then the
  wrong ones, the position PI and the guard scale with the wrong k_T.
variants:
  - name: sensors_only
    overrides: [sensors.mru_noise_m=0.01, sensors.mru_delay_s=0.05]
  - name: kT+20_B+30
    overrides: [sensors.mru_noise_m=0.01, sensors.mru_delay_s=0.05]
    nameplate: {compensator.initial_pressure_pa: 1.2, compensator.damping_coefficient: 1.3}
  - name: kT+20_B-30
    overrides: [sensors.mru_noise_m=0.01, sensors.mru_delay_s=0.05]
    nameplate: {compensator.initial_pressure_pa: 1.2, compensator.damping_coefficient: 0.7}
  - name: kT-20_B+30
    overrides: [sensors.mru_noise_m=0.01, sensors.mru_delay_s=0.05]
    nameplate: {compensator.initial_pressure_pa: 0.8, compensator.damping_coefficient: 1.3}
  - name: kT-20_B-30
    overrides: [sensors.mru_noise_m=0.01, sensors.mru_delay_s=0.05]
    nameplate: {compensator.initial_pressure_pa: 0.8, compensator.damping_coefficient: 0.7}
targets:
  wob_heave_reduction_min: 0.50
  bounce_events_max: 0
  stroke_within_limits: true
  stable: true

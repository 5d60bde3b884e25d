# Compensator sizing: gas volume V0 x heave amplitude h_s (3 x 3 = 9 cases, 240 s each).
# Base: the Section 3.3 case (config/default.yaml: SL = 15 m drift, 11.2 s heave).
# k_T = A_c^2 P0 a / V0 (eq A25): halving V0 doubles the gas-spring stiffness.
# Look at: the WOB heave component (true amplitude, N), the compensator stroke range (m), the
# minimum WOB (bounce below 0) and the bounce entries.
#   drillstring-sim sweep config/sweeps/compensator_gas_heave.yaml --out sweeps/gas_heave --report
description: compensator gas volume x heave amplitude (WOB heave component and stroke)
base: default
grid:
  compensator.gas_volume_m3: [5.25, 10.5, 21.0]   # m^3; 10.5 = Table 4
  platform.heave.amplitude_m: [0.5, 1.0, 1.5]     # m; Section 3.5's amplitudes
report:
  metrics:
    - metrics.spectra.wob.components.heave.true_amp
    - metrics.stroke.range
    - metrics.wob.min
    - metrics.events.bounce_entries

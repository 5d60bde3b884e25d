# Lateral response: slow-drift amplitude SL x tidal surface current v_d (4 x 4 = 16 cases).
# Base: the Section 3.3 case (drift mean S0 = 20 m, TL = 80 s, heave 0.5 m).
# Look at: the lateral displacement range at mid seawater depth (twice the mid-span lateral
# amplitude, m), the top tension (max and range, N) and the top axial displacement.
#   drillstring-sim sweep config/sweeps/drift_current.yaml --out sweeps/drift_current --report
description: drift amplitude x current speed (mid-span lateral amplitude, top tension)
base: default
grid:
  platform.drift.amplitude_m: [5.0, 10.0, 15.0, 20.0]          # m; Section 3.3's SL values
  sea.current.tidal_surface_speed_m_s: [0.0, 0.5, 0.93, 1.4]   # m/s; 0.93 = Table 5
report:
  metrics:
    - metrics.mid_seawater_u.range
    - metrics.top_tension.max
    - metrics.top_tension.range
    - metrics.top_displacement.max_abs

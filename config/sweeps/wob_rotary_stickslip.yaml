# Stick-slip map: static WOB x rotary speed (5 x 5 = 25 cases), the classic stability map.
# Base: the Section 3.3 string (2650 m, Table 4) with the platform held still (no heave, no
# drift) so that the map shows the string's own torsional stick-slip; delete the two `set`
# lines to map it in the Section 3.3 sea state instead.
# Look at: the stick fraction (share of the record with |bit speed| < 0.1 rad/s), the
# stick-slip severity ((max - min) / (2 mean) of the bit speed) and the peak bit speed.
#   drillstring-sim sweep config/sweeps/wob_rotary_stickslip.yaml --out sweeps/stickslip --report
description: WOB x rotary speed (stick-slip map, platform still)
base: default
set:
  platform.heave.amplitude_m: 0.0
  platform.drift.amplitude_m: 0.0
grid:
  bit_rock.wob_static_n: [40000.0, 60000.0, 80000.0, 100000.0, 120000.0]   # N; 80 kN = Table 6
  top_drive.rotary_speed_rad_s: [2.0, 4.0, 6.0, 8.0, 10.0]                  # rad/s; 5 = Table 4
report:
  metrics:
    - summary.stick_fraction
    - metrics.stick_slip.severity
    - metrics.bit_speed.max_over_rotary
    - metrics.stick_slip.frequency_hz

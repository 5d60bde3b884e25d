# The sweep benchmark: 12 cases of the Section 3.3 case, 25 m elements, 60 s records (about
# 10 s of one core each), 4 gas volumes x 3 heave amplitudes. Speed-up of 2 workers against 1:
#   drillstring-sim sweep config/sweeps/bench12.yaml --out /tmp/bench12 --bench-workers 1,2 --json
description: benchmark (12 short cases, 25 m elements, 60 s)
base: default
set:
  numerics.element_length_m: 25.0
  numerics.record_length_s: 60.0
grid:
  compensator.gas_volume_m3: [5.25, 10.5, 15.75, 21.0]
  platform.heave.amplitude_m: [0.5, 1.0, 1.5]

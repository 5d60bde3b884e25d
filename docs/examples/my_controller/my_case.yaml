# My case: a 1650 m string in 100 m of calm water, the rotary at 6 rad/s (every other key takes
# its default, docs/config.md).
string:
  segments:
    - {name: drill_pipe, length_m: 1500.0, od_m: 0.127, id_m: 0.1086, material: steel}
    - {name: drill_collar, length_m: 150.0, od_m: 0.2286, id_m: 0.0762, material: steel}
  materials:
    steel: {density_kg_m3: 7850.0, youngs_modulus_pa: 2.1e+11, shear_modulus_pa: 7.96e+10}
well: {water_depth_m: 100.0}
sea: {current: {enabled: false}, waves: {enabled: false}}
platform:
  heave: {amplitude_m: 0.0}
  drift: {mean_m: 0.0, amplitude_m: 0.0}
top_drive: {rotary_speed_rad_s: 6.0}

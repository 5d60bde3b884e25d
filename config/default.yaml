# drillstring_sim default configuration.
#
# Case: paper Section 3.3 with slow-drift amplitude SL = 15 m (platform drifts 5-35 m):
# S0 = 20 m, SL = 15 m, TL = 80 s, phase pi/2; heave 0.5 m at 11.2 s; Tables 4-6.
# The same values as config/cases/s3_3_sl15.yaml.
# Units are SI; every key name carries its unit. Reference: docs/config.md.
# Model frame: z down from the rig floor (= sea level); x along the drift and the current.

string:
  segments:                          # top to bottom (Table 4; MODEL_NOTES 1)
    - name: drill_pipe               # label in outputs and messages
      length_m: 2500.0               # m, 0-2500 m
      od_m: 0.127                    # m, outer diameter (5 in)
      id_m: 0.1086                   # m, inner diameter
      material: steel                # a key of string.materials
    - name: drill_collar             # label
      length_m: 150.0                # m, 2500-2650 m, bit at 2650 m
      od_m: 0.2286                   # m (9 in)
      id_m: 0.0762                   # m
      material: steel                # a key of string.materials
  materials:
    steel:                           # material name, used by the segments
      density_kg_m3: 7850.0          # kg/m^3, rho_s (Table 4)
      youngs_modulus_pa: 2.1e+11     # Pa, E = 210 GPa (Table 4)
      shear_modulus_pa: 7.96e+10     # Pa, G = 79.6 GPa (Table 4)
  top_mass_kg: 0.0                   # kg, lumped top mass m_T; not in the paper (MODEL_NOTES 2)

well:
  water_depth_m: 1200.0              # m, mudline depth H = wellhead (eq 42, Table 5)
  hole_diameter_m: 0.311             # m, bit diameter 2 x 0.1555 (not given; MODEL_NOTES 1)
  wall_friction: 0.3                 # -, mu_w (eq 44, Table 6)
  contact_stiffness_n_m1_5: null     # N/m^1.5, K_h; null: Hertz formula of eq 44 per segment
  friction_velocity_m_s: 0.01        # m/s, regularisation of the wall-friction sign
  contact_length_m: 10.0             # m, K_h acts per this length of string (per-metre law)
  inclination_rad: 0.0175            # rad, hole inclination (1 deg): weight pushes to the low side
  inclination_azimuth_rad: 0.0       # rad, low side of the hole from the model x axis

fluids:
  seawater_density_kg_m3: 1025.0     # kg/m^3, rho_w (Table 5)
  internal_density_kg_m3: 1025.0     # kg/m^3, mud inside the string (not given: seawater)
  annulus_density_kg_m3: 1025.0      # kg/m^3, fluid outside the string in the hole (seawater)
  gravity_m_s2: 9.81                 # m/s^2

sea:
  current:                           # eq A27
    enabled: true                    # apply the current load
    tidal_surface_speed_m_s: 0.93    # m/s, v_d (Table 5)
    wind_speed_m_s: 15.43            # m/s, v_w (Table 5)
    wind_factor: 0.03                # -, k_w (Table 5)
    ekman_depth_m: 200.0             # m, friction depth M (Table 5)
    direction_rad: 0.0               # rad, from the model x axis (along the drift)
  waves:                             # Airy, eq A28
    enabled: true                    # apply the wave kinematics
    height_m: 6.0                    # m (Table 5)
    period_s: 11.2                   # s (Table 5)
    wavelength_m: null               # m; null: dispersion (Table 5's 10.2 m is impossible)
    direction_rad: 0.0               # rad
  drag_zones:                        # C_D by depth, top to bottom (Table 5)
    - to_depth_m: 150.0              # m, surface to 150 m
      drag_coefficient: 1.2          # -, C_D
    - to_depth_m: 1200.0             # m, 150 m to the mudline
      drag_coefficient: 0.7          # -, C_D
  inertia_coefficient: 2.0           # -, C_M (eq 43, Table 5)
  hole_added_mass_coefficient: 1.0   # -, C_a below the mudline (MODEL_NOTES 2)

platform:
  heave:                             # h_s*sin(2*pi*t/T + phase), up positive (eq 41)
    amplitude_m: 0.5                 # m, h_s (Section 3.3)
    period_s: 11.2                   # s, = wave period (Section 3.3)
    phase_rad: 0.0                   # rad
  drift:                             # S0 + SL*sin(2*pi*t/TL - alpha_L) (eq 40)
    mean_m: 20.0                     # m, S0 (starts at S0 - SL = 5 m, Section 3.3)
    amplitude_m: 15.0                # m, SL
    period_s: 80.0                   # s, TL
    phase_rad: 1.5707963267948966    # rad, alpha_L = pi/2: zero drift velocity at t = 0
    direction_rad: 0.0               # rad, theta_d (eq 39): along x

compensator:                         # passive heave compensator (eq A25 corrected, MODEL_NOTES 6)
  enabled: true                      # false: the top follows the platform heave rigidly
  piston_area_m2: 0.24               # m^2, A_c (Table 4)
  initial_pressure_pa: 3.25e+6       # Pa, P0 (Table 4)
  gas_volume_m3: 10.5                # m^3, V0 (Table 4)
  heat_capacity_ratio: 1.2           # -, a (Table 4); k_T = A_c^2 P0 a / V0 = 21 394 N/m
  damping_coefficient: 2860.0        # N (s/m)^alpha, B (eq A25)
  damping_exponent: 0.52             # -, alpha (eq A25)
  velocity_regularisation_m_s: 0.001 # m/s, damper law linearised below this stroke speed
  stroke_limits_m: [-3.8, 3.8]       # m, [min, max] end stops (z down), 25 ft stroke; paper: none
  end_stop_stiffness_n_m: 1.0e+7     # N/m, used only with stroke_limits_m

top_drive:
  mode: prescribed                   # prescribed (the paper) | pi (inertia + PI controller)
  rotary_speed_rad_s: 5.0            # rad/s, Omega (Table 4)
  ramp_time_s: 0.0                   # s; 0: step at t = 0, as the paper
  inertia_kg_m2: 500.0               # kg m^2, pi mode only
  kp_nm_s_rad: 20000.0               # N m s/rad, pi mode only
  ki_nm_rad: 5000.0                  # N m/rad, pi mode only
  torque_limit_nm: 60000.0           # N m, pi mode only

bit_rock:                            # eq 45, A29-A30 corrected (MODEL_NOTES 9)
  wob_static_n: 80000.0              # N, W_b0 (Table 6)
  rock_stiffness_n_m: 2.0e+7         # N/m, k_c = 20 kN/mm
  bit_radius_m: 0.1555               # m, R_b (Table 4)
  static_friction: 0.8               # -, mu_s (Table 6)
  coulomb_friction: 0.5              # -, mu_c (Table 6)
  decay_s_rad: 0.9                   # s/rad, gamma (Table 6)
  stick_velocity_rad_s: 1.0e-6       # rad/s, V_d (Table 6, printed as m/s)
  penetration:                       # rock surface under the bit (docs/model.md "Drilling ahead")
    model: none                      # none (the paper: fixed rock) | detournay
    drilling_strength_pa: 5.0e+7     # Pa, S = zeta epsilon
    contact_wob_n: 0.0               # N, W_f (wear flats; 0: a sharp bit)

drawworks:                           # the block as a speed-controlled drive (model/drawworks.py)
  enabled: false                     # false: the paper's fixed top
  block_velocity_m_s: 0.0            # m/s, embedded command, up positive
  speed_limit_m_s: 1.0               # m/s
  acceleration_limit_m_s2: 0.5       # m/s^2
  travel_range_m: [0.0, 30.0]        # m, a stand; the ends stop the block
  initial_position_m: 28.0           # m, block height at the static state

damping:                             # Rayleigh per direction (eqs 34-37, MODEL_NOTES 4)
  ratio: 0.03                        # -, xi0 (eq 35)
  mode_i: 1                          # first mode of the fit
  mode_j: 10                         # tenth mode of the fit
  coupling_damping: true             # damping on the coupling tangent (eq 36b corrected)
  torsion_reference: absolute        # absolute | relative (to the rotary speed)

numerics:
  preset: null                       # reference | fast | hil: sets dt_s, element_length_m (docs/config.md); keys written here win
  dt_s: 0.001                        # s, Newmark average-acceleration step (MODEL_NOTES 5)
  element_length_m: 10.0             # m, target element length
  coupling: two_way                  # two_way | i1 | i2 | linear (Sections 2.4-2.5)
  newton_tolerance: 1.0e-8           # -, relative residual
  max_newton_iterations: 25          # per step; beyond it: refresh, then subdivision
  max_step_subdivision_levels: 6     # a failed step is re-solved in 2, 4, .. 64 substeps
  refresh_interval_s: 0.05           # s, tangent / coupling-damping refresh period
  static_tolerance: 1.0e-6           # -, relative residual of the static state (eq 46)
  output_period_s: 0.01              # s, one output sample (Simulator.advance)
  record_length_s: 240.0             # s, the paper's record length
  initial_state: static              # static (eq 46) | steady_rotation
  monitor_depth_m: 1250.0            # m, second torsion output point (paper: 1250 m)
  newmark_gamma: 0.5                 # -, Newmark gamma (0.5: average acceleration, MODEL_NOTES 5)

inputs:                              # controller inputs (model/inputs.py, docs/model.md)
  hold_max_s: 0.5                    # s, a new sample is reached over min(update interval, this)
  heave_limit_m: 3.0                 # m, physical range of |heave| (and of heave.amplitude_m)
  heave_speed_limit_m_s: 3.0         # m/s, vessel heave speed (slew limit)
  heave_acceleration_limit_m_s2: 3.0 # m/s^2, vessel heave acceleration, ~0.3 g (slew limit)
  drift_limit_fraction_of_depth: 0.1 # -, |drift| range as a fraction of the water depth (120 m)
  drift_speed_limit_m_s: 3.0         # m/s, vessel drift speed (slew limit)
  drift_acceleration_limit_m_s2: 0.5 # m/s^2, vessel drift acceleration (slew limit)
  rotary_speed_limit_rad_s: 25.0     # rad/s, physical range of the rotary speed (239 rpm)
  rotary_acceleration_limit_rad_s2: 3.0  # rad/s^2, top-drive acceleration (slew limit)
  compensator_force_limit_n: 5.0e+5  # N, physical range of |active compensator force|
  compensator_force_rate_limit_n_s: 1.0e+6  # N/s, active force rate (slew limit)
  plausible_stroke_m: 3.8            # m, half stroke of a real compensator (25 ft total)

sensors:                             # the rig's sensors as the controllers see them (measurements.py)
  mru_noise_m: 0.0                   # m, white noise on the MRU heave (standard deviation)
  mru_delay_s: 0.0                   # s, MRU latency
  mru_bias_m_per_h: 0.0              # m/h, growth rate of the MRU heave bias
  mru_seed: 0                        # -, seed of the MRU noise

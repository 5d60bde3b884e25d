# drillstring_sim case: s2_8_ld_wells
#
# Paper Section 2.8 (2), Table 3: the Ledong wells LD-A..LD-D (South China Sea), whose stick
# and slip times the paper compares with the measured ROP (Fig. 8). This file is well LD-A at
# 80 kN and 5.23 rad/s; config/sweeps/ld_wells.yaml varies the well, the WOB and the rotary
# speed over Table 3's ranges.
#
# Table 3 gives: well depths 4000/4050/4430/4260 m, drill pipe 0.1397/0.1186 m, HWDP 132 m of
# 0.1397/0.0825 m, BHA 88.49-159.28 m of 0.2032/0.08573 or 0.1651/0.0572 m, WOB 30-180 kN,
# rotary speed 5.23-13.39 rad/s, 40 s simulated. It does not say which well has which BHA,
# nor the hole size, the water depth, the bit or the rock. Assumed here (and in the sweep):
# the 8 in BHA in a 12 1/4 in hole for LD-A and LD-B, the 6 1/2 in BHA in an 8 1/2 in hole
# for LD-C and LD-D, the BHA lengths spread over Table 3's range in the wells' order (LD-A the
# shortest), 100 m of water (as for the Kyllingstad & Nessjoen string), the platform still, no
# current or waves, Table 6's bit friction, and the detournay cutting law with its defaults
# (docs/model.md). The WOB is held: the top hangs from a soft gas spring (the compensator with
# 10.7 times Table 4's gas volume, k_T = 2.0 kN/m), so that the WOB stays within a few kN of
# its set value over the 40 s while the bit drills (a constant hook load, what a driller
# holds), and the ROP is the model's.
# Reference: docs/config.md, docs/validation.md (claim s2_8_ld_trend).

string:
  segments:                          # top to bottom (Table 1)
    - name: drill_pipe               # label
      length_m: 3779.51              # m, well depth 4000 m - HWDP - BHA (LD-A)
      od_m: 0.1397                   # m, 5 1/2 in (Table 3)
      id_m: 0.1186                   # m (Table 3)
      material: steel                # a key of string.materials
    - name: hwdp                     # label, heavy-weight drill pipe
      length_m: 132.0                # m (Table 3)
      od_m: 0.1397                   # m (Table 3)
      id_m: 0.0825                   # m (Table 3)
      material: steel                # a key of string.materials
    - name: bha                      # label
      length_m: 88.49                # m, Table 3's shortest (LD-A, assumed), bit at 4000 m
      od_m: 0.2032                   # m, 8 in (Table 3)
      id_m: 0.08573                  # m (Table 3)
      material: steel                # a key of string.materials
  materials:
    steel:                           # material name, used by the segments
      density_kg_m3: 7850.0          # kg/m^3, rho_s (Table 4)
      youngs_modulus_pa: 2.1e+11     # Pa, E = 210 GPa (Table 4)
      shear_modulus_pa: 7.96e+10     # Pa, G = 79.6 GPa (Table 4)
  top_mass_kg: 0.0                   # kg, lumped top mass m_T; not in the paper (MODEL_NOTES 2)

well:
  water_depth_m: 100.0               # m, assumed (Table 3 gives none)
  hole_diameter_m: 0.311             # m, 12 1/4 in for the 8 in BHA (assumed; Table 3 gives none)
  wall_friction: 0.3                 # -, mu_w (eq 44, Table 6)
  contact_stiffness_n_m1_5: null     # N/m^1.5, K_h; null: Hertz formula of eq 44 per segment
  friction_velocity_m_s: 0.01        # m/s, regularisation of the wall-friction sign

fluids:
  seawater_density_kg_m3: 1025.0     # kg/m^3, rho_w (Table 5)
  internal_density_kg_m3: 1025.0     # kg/m^3, mud inside the string (not given: seawater)
  annulus_density_kg_m3: 1025.0      # kg/m^3, fluid outside the string in the hole (seawater)
  gravity_m_s2: 9.81                 # m/s^2

sea:
  current:                           # eq A27
    enabled: false                   # assumed: no current
    tidal_surface_speed_m_s: 0.93    # m/s, v_d (Table 5)
    wind_speed_m_s: 15.43            # m/s, v_w (Table 5)
    wind_factor: 0.03                # -, k_w (Table 5)
    ekman_depth_m: 200.0             # m, friction depth M (Table 5)
    direction_rad: 0.0               # rad, from the model x axis (along the drift)
  waves:                             # Airy, eq A28
    enabled: false                   # assumed: no waves
    height_m: 6.0                    # m (Table 5)
    period_s: 11.2                   # s (Table 5)
    wavelength_m: null               # m; null: dispersion (Table 5's 10.2 m is impossible)
    direction_rad: 0.0               # rad
  drag_zones:                        # C_D by depth (unused: current and waves are off)
    - to_depth_m: 100.0              # m, surface to the mudline (assumed 100 m water)
      drag_coefficient: 1.2          # -, C_D
  inertia_coefficient: 2.0           # -, C_M (eq 43, Table 5)
  hole_added_mass_coefficient: 1.0   # -, C_a below the mudline (MODEL_NOTES 2)

platform:
  heave:                             # h_s*sin(2*pi*t/T + phase), up positive (eq 41)
    amplitude_m: 0.0                 # m, no heave
    period_s: 11.2                   # s, = wave period (Section 3.3)
    phase_rad: 0.0                   # rad
  drift:                             # S0 + SL*sin(2*pi*t/TL - alpha_L) (eq 40)
    mean_m: 0.0                      # m, no offset
    amplitude_m: 0.0                 # m, no drift
    period_s: 80.0                   # s, TL
    phase_rad: 1.5707963267948966    # rad, alpha_L = pi/2: zero drift velocity at t = 0
    direction_rad: 0.0               # rad, theta_d (eq 39): along x

compensator:                         # passive heave compensator (eq A25 corrected, MODEL_NOTES 6)
  enabled: true                      # a soft spring: the hook load (and the WOB) held
  piston_area_m2: 0.24               # m^2, A_c (Table 4)
  initial_pressure_pa: 3.25e+6       # Pa, P0 (Table 4)
  gas_volume_m3: 112.32              # m^3, 10.7 x Table 4's V0: k_T = 2.0 kN/m
  heat_capacity_ratio: 1.2           # -, a (Table 4); k_T = A_c^2 P0 a / V0 = 2 000 N/m
  damping_coefficient: 2860.0        # N (s/m)^alpha, B (eq A25)
  damping_exponent: 0.52             # -, alpha (eq A25)
  velocity_regularisation_m_s: 0.001 # m/s, damper law linearised below this stroke speed
  stroke_limits_m: [-3.8, 3.8]       # m, [min, max] end stops (z down), 25 ft stroke; paper: none
  end_stop_stiffness_n_m: 1.0e+7     # N/m, used only with stroke_limits_m

top_drive:
  mode: prescribed                   # prescribed (the paper) | pi (inertia + PI controller)
  rotary_speed_rad_s: 5.23           # rad/s, Table 3's lowest
  ramp_time_s: 0.0                   # s; 0: step at t = 0, as the paper
  inertia_kg_m2: 500.0               # kg m^2, pi mode only
  kp_nm_s_rad: 20000.0               # N m s/rad, pi mode only
  ki_nm_rad: 5000.0                  # N m/rad, pi mode only
  torque_limit_nm: 60000.0           # N m, pi mode only

bit_rock:                            # eq 45, A29-A30 corrected (MODEL_NOTES 9)
  wob_static_n: 80000.0              # N, W_b0: within Table 3's 30-180 kN
  rock_stiffness_n_m: 2.0e+7         # N/m, k_c = 20 kN/mm
  bit_radius_m: 0.1555               # m, R_b: a 12 1/4 in bit (assumed, as Table 4)
  static_friction: 0.8               # -, mu_s (Table 6)
  coulomb_friction: 0.5              # -, mu_c (Table 6)
  decay_s_rad: 0.9                   # s/rad, gamma (Table 6)
  stick_velocity_rad_s: 1.0e-6       # rad/s, V_d (Table 6, printed as m/s)
  penetration:                       # the rock surface under the bit (docs/model.md)
    model: detournay                 # the rate-independent cutting law (Detournay & Defourny 1992)
    drilling_strength_pa: 5.0e+7     # Pa, S: the default (docs/model.md), Table 3 gives none
    contact_wob_n: 0.0               # N, W_f: a sharp bit (the default)

damping:                             # Rayleigh per direction (eqs 34-37, MODEL_NOTES 4)
  ratio: 0.03                        # -, xi0 (eq 35)
  mode_i: 1                          # first mode of the fit
  mode_j: 10                         # tenth mode of the fit
  coupling_damping: true             # damping on the coupling tangent (eq 36b corrected)
  torsion_reference: absolute        # absolute | relative (to the rotary speed)

numerics:
  dt_s: 0.001                        # s, Newmark average-acceleration step (MODEL_NOTES 5)
  element_length_m: 10.0             # m, target element length
  coupling: two_way                  # two_way | i1 | i2 | linear (Sections 2.4-2.5)
  newton_tolerance: 1.0e-8           # -, relative residual
  max_newton_iterations: 25          # per step; beyond it: SolverError
  refresh_interval_s: 0.05           # s, tangent / coupling-damping refresh period
  static_tolerance: 1.0e-6           # -, relative residual of the static state (eq 46)
  output_period_s: 0.01              # s, one output sample (Simulator.advance)
  record_length_s: 40.0              # s, Table 3's simulation time
  initial_state: static              # static (eq 46) | steady_rotation
  monitor_depth_m: 2000.0            # m, middle of the 4000 m string
  newmark_gamma: 0.5                 # -, Newmark gamma (0.5: average acceleration, MODEL_NOTES 5)

# HIL scenario: a drill-off test, the rig's way of measuring the rock's drilling response.
name: drilloff_test
description: >
  Drill at a steady 120 kN, then lock the block (the drawworks brake) for 200 s and record
  the WOB as the bit drills off; the ROP is the rate at which the string's stretch is drilled
  away, ROP = -(1 / k_s) dW/dt, with k_s the string's axial stiffness. The fit of ROP against
  WOB gives the drilling strength S and the contact force W_f of the detournay law
  (ROP = omega (W - W_f) / (2 pi a S)), reported beside the configured ones. The compensator is
  locked (disabled) and the platform still, as for a drill-off test on a floater in calm
  weather: through the gas spring (21 kN/m) the decay would take 20 times longer. Target
  (issue 19): S recovered within 10 %.
case: null
overrides:
  - numerics.element_length_m=20
  - platform.heave.amplitude_m=0.0
  - platform.drift.amplitude_m=0.0
  - compensator.enabled=false
  - bit_rock.penetration.model=detournay
  - bit_rock.penetration.contact_wob_n=10000.0   # a worn bit: 10 kN on the wear flats
  - drawworks.enabled=true
  - drawworks.initial_position_m=26.0
duration_s: 600.0
analysis_start_s: 300.0
controllers:
  - node: autodriller_node
    parameters:
      wob_setpoint_n: 120000.0
      drilloff_start_s: 320.0
      drilloff_duration_s: 200.0
gains: >
  automatic from /sim/config, as autodriller_wob_steps, with k_h = the string alone (no
  compensator in line). The drill-off fit uses only surface signals and nameplates: the hook
  load (tared off bottom), the block, the top-drive speed, k_s and the bit radius.
targets:                                     # issue 19: the drill-off test recovers S
  drilloff_strength_error_pct_max: 10.0      # S from the surface signals within 10 %
  bounce_events_max: 0                       # drilling off tends to W_f = 10 kN > 0: on bottom
                                             # (no "stable": the procedure itself moves the
                                             # WOB 120 -> 10 -> 120 kN in the window)

# The paper's Section 2.8 (2): the Ledong wells LD-A..LD-D (Table 3), stick time and slip time
# against the ROP (Fig. 8: "stick time negatively correlated with ROP, slip time positively").
# Base: config/cases/s2_8_ld_wells.yaml (well LD-A, its assumptions stated there: the hole and
# bit sizes, the water depth, the platform still, a held WOB, the detournay law's defaults).
# Four wells (zip: depth, BHA length and size, hole and bit) x WOB x rotary speed over Table 3's
# ranges, 40 s each: 48 cases. The drill pipe's length is the well depth less the HWDP (132 m)
# and the BHA. Look at: stick time and slip time against the ROP, their rank correlations
# (sweep-report's scatter section), claim s2_8_ld_trend of validate.
#   drillstring-sim sweep config/sweeps/ld_wells.yaml --out sweeps/ld_wells --report
description: Ledong wells LD-A..D (Table 3), WOB x rotary speed, detournay law
base: ../cases/s2_8_ld_wells.yaml
set:
  numerics.element_length_m: 20.0            # 200-220 elements per well (10 m: twice the cost)
zip:                                          # LD-A, LD-B, LD-C, LD-D
  string.segments.0.length_m: [3779.51, 3805.91, 4162.32, 3968.72]   # depth - 132 - BHA
  string.segments.2.length_m: [88.49, 112.09, 135.68, 159.28]        # Table 3: 88.49-159.28 m
  string.segments.2.od_m: [0.2032, 0.2032, 0.1651, 0.1651]           # 8 in, 6 1/2 in (Table 3)
  string.segments.2.id_m: [0.08573, 0.08573, 0.0572, 0.0572]         # (Table 3)
  well.hole_diameter_m: [0.311, 0.311, 0.2159, 0.2159]               # 12 1/4, 8 1/2 in (assumed)
  bit_rock.bit_radius_m: [0.1555, 0.1555, 0.10795, 0.10795]          # the bit of that hole
  numerics.monitor_depth_m: [2000.0, 2025.0, 2215.0, 2130.0]         # mid-string
grid:
  bit_rock.wob_static_n: [30000.0, 80000.0, 130000.0, 180000.0]      # N, Table 3: 30-180 kN
  top_drive.rotary_speed_rad_s: [5.23, 9.31, 13.39]                  # rad/s, Table 3: 5.23-13.39
report:
  metrics:
    - metrics.drilling.rop_mean_m_s
    - metrics.stick_slip.stick_fraction
    - metrics.stick_slip.stick_time_s
    - metrics.stick_slip.slip_time_s
  scatter:                                    # y against x for every case, with Spearman's rho
    x: metrics.drilling.rop_mean_m_s
    y: [metrics.stick_slip.stick_total_s, metrics.stick_slip.slip_total_s,
        metrics.stick_slip.stick_time_s, metrics.stick_slip.slip_time_s]
    colour: bit_rock.wob_static_n

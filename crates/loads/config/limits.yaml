# Structural limits of the spanwise morphing wing UAV, for the morphwing loads monitor.
#
# Paper: Wu, Tong, Zhang, Zhao, "Design and Dynamic Analysis of a Spanwise Morphing Wing for
# Mars Exploration", Aerospace Science and Technology (2024), doi:10.1016/j.ast.2024.109586
# (section numbers as in ../shared/reference/seed-spanwise-morphing-wing.txt).
# Every value below is either the paper's (its section is given) or a default of ours, with the
# reasoning. Units are SI (Pa, m, kg, s, m/s); load factors are in g (g0 = 9.80665 m/s^2).
# Every field is optional: a field left out takes the value shown here. Unknown fields are an
# error (a misspelt limit must not be silently ignored).

load_factor:
  # Paper sect. 5: the overload flight test is flown to "2.5g maximum forward overload".
  limit_positive_g: 2.5
  # Paper sect. 5: "... and 1g maximum reverse overload".
  limit_negative_g: -1.0
  # Not in the paper. Ultimate = limit x 1.5 (14 CFR 23.303; CS-22 for sailplanes the same).
  factor_of_safety: 1.5
  # Not in the paper. WARNING when |n_z| is beyond this fraction of the limit on its side
  # (0.9: +2.25 g, -0.9 g). Leaves 0.25 g before the positive limit for the pilot to react, and a
  # test point flown to the paper's 2.5 g target shows WARNING (the right cue), not OK.
  warning_fraction: 0.9

materials:
  # Paper sect. 4.1 (Table 3) and 4.3: skeleton PLA, yield strength 60 MPa. The peak skeleton
  # stress is at the rib-rod joint, which is PLA: this is the skeleton allowable.
  skeleton_yield_pa: 60.0e+6
  # Paper sect. 4.3: bearings and axles, stainless steel, 260 MPa. Recorded for the report; the
  # paper gives no stress figure for them, so no margin is computed against it.
  bearing_yield_pa: 260.0e+6
  # Paper sect. 4.3: skin PET 0.2 mm, yield 50 MPa. The paper gives no skin stress figure (only
  # "below 50 MPa"), so the skin is checked by its deflection criterion, not by stress.
  skin_yield_pa: 50.0e+6

fsi_reference:
  # Paper sect. 4.3: peak skeleton (von Mises) stress in the one-way FSI case, at the rib-rod joint.
  skeleton_stress_pa: 10.356e+6
  # Paper sect. 4.3: peak out-of-plane skin deflection in the same case.
  skin_deflection_m: 1.47e-3
  # ASSUMPTION (the paper does not state the load factor of its FSI case): the FSI case is
  # taken to correspond to the load factor its own flow conditions give the Table 1 aircraft.
  # Sect. 4.2: rho 1.15 kg/m^3, Ma 0.059 at 320 K (V = 0.059 x sqrt(1.4 x 287.05 x 320) =
  # 21.16 m/s, q = 0.5 x 1.15 x 21.16^2 = 257.5 Pa), AOA 6 deg; with the lift-curve slope below
  # (5.236 /rad, zero-lift angle taken as 0) C_L = 0.548, i.e. 141 Pa of lift per m^2 of wing,
  # against the wing loading W/S = 3.01 x 9.80665 / 0.40 = 73.8 Pa: n_ref = 141 / 73.8 = 1.91,
  # rounded down to 1.9. Stress and deflection are taken to scale linearly with |n_z| from it:
  #   stress(n) = skeleton_stress_pa |n| / n_ref, deflection(n) = skin_deflection_m |n| / n_ref.
  # Rounding down and ignoring camber (a negative zero-lift angle would raise C_L and n_ref) keep
  # this on the conservative side of that reading. The most conservative reading, "the cruise
  # case is level flight", is n_ref = 1: then the skin reaches its criterion at 1.36 g and every
  # +2.5 g pull-up (flown without damage in the paper's sect. 5) shows a skin margin of -0.46;
  # set 1.0 here for that reading.
  reference_load_factor_g: 1.9
  # Paper sect. 4.3: the skin's out-of-plane deflection must stay below 0.5 % of the chord.
  skin_criterion_fraction: 0.005
  # The chord the 0.5 % criterion is applied to. The paper's own check reads
  # "0.5 % of the chord length (400 mm x 0.5 % = 2 mm)" (sect. 4.3), while Table 1 gives a
  # 0.20 m wing chord and the FSI rib chord is 144 mm (sect. 4.2). We default to the paper's
  # printed 400 mm (allowable 2.0 mm): it is the criterion the authors applied and under which
  # their FSI result passes (1.47 mm < 2 mm) and the flight test found no damage. With Table 1's
  # 0.20 m chord the allowable is 1.0 mm and the 1.47 mm reference already exceeds it at 1 g
  # (skin margin -0.32 in level flight); with 0.144 m it is 0.72 mm. Set 0.20 for that reading.
  # With 2 mm and n_ref = 1.9 the skin reaches its criterion at 1.9 x 2 / 1.47 = 2.59 g.
  skin_criterion_chord_m: 0.40

monitor:
  # Filter applied to n_z before the comparison: none | lowpass:<cutoff Hz> |
  # moving-average:<window s>. Not in the paper. Default none: autopilots already low-pass their
  # accelerometers (ArduPilot INS_ACCEL_FILTER 20 Hz, PX4 IMU_ACCEL_CUTOFF 30 Hz), and the raw
  # value is the conservative one to hold against a structural limit.
  filter: none
  # Not in the paper. A gap between samples longer than this restarts the filter (what the signal
  # did in a telemetry drop-out is unknown): five missing samples at a 10 Hz telemetry rate.
  filter_max_gap_s: 0.5
  # Not in the paper. The wing "carries load" when |n_z| exceeds this; carrying load while
  # released but not every unit locked is CRITICAL. A wing deploying after release from the
  # carrier is meant to be essentially unloaded (the simulated UAV flies the release in a ~0 g
  # push-over), so half of the level-flight load is clearly "loaded". A stowed wing (not yet
  # released, folded and held by the dragrope, sect. 2.5) is never CRITICAL: its units are not
  # meant to be locked and the carrier, not the wing, carries the aircraft.
  carries_load_threshold_g: 0.5
  # Not in the paper. Episode end hysteresis [g]: an episode beyond threshold T ends when |n_z|
  # falls to |T| - hysteresis. 0 = off, so episodes are exactly "samples beyond the threshold".
  hysteresis_g: 0.0
  # Not in the paper. Episodes shorter than this are dropped (and announced only once they last
  # this long). 0 = off: every sample beyond a threshold counts.
  min_duration_s: 0.0
  # Not in the paper. An airspeed older than this is not attached to an IMU sample (VFR_HUD comes
  # at 4-10 Hz; one second at manoeuvring speeds is stale).
  airspeed_max_age_s: 1.0

report:
  # Events kept in the report's list (all are counted); bounds memory on a noisy signal.
  max_events: 10000
  # Time buckets kept for the plots; each keeps its min/max n_z (and fastest) sample, so peaks
  # survive decimation and memory stays flat whatever the length of the flight.
  plot_buckets: 2048

aircraft:
  # Table 1: total mass 3.01 kg.
  mass_kg: 3.01
  # Table 1: wing area 0.40 m^2.
  wing_area_m2: 0.40
  # Table 1: wing chord 0.20 m (mean geometric chord, used in the gust mass ratio).
  mean_chord_m: 0.20
  # Table 1: wingspan 2.00 m (aspect ratio 10).
  span_m: 2.00
  # Not in the paper. Maximum lift coefficient of the whole aircraft: an unflapped, high aspect
  # ratio wing at Re ~ 1.5-2.7e5 (0.20 m chord, 10-20 m/s) with a cambered low-Re section
  # (c_l,max ~ 1.3-1.4) gives C_L,max ~ 0.9 c_l,max ~ 1.2. The simulated UAV uses the same value.
  cl_max: 1.2
  # Not in the paper. Negative (inverted) maximum lift coefficient: a cambered section stalls
  # earlier inverted, typically -0.6 to -0.9; -0.8. The simulated UAV uses the same value.
  cl_min: -0.8
  # Not in the paper. Lift-curve slope of the wing [1/rad], lifting-line estimate for an unswept
  # wing of aspect ratio 10: 2 pi AR / (AR + 2) = 5.236 /rad.
  lift_curve_slope_per_rad: 5.236
  # ISA sea-level density [kg/m^3]: airspeeds on the V-n diagram are equivalent airspeeds (EAS),
  # referred to it. (The FSI's 1.15 kg/m^3 of sect. 4.2 is that case's test condition.)
  air_density_kgpm3: 1.225
  # Design cruise speed V_C [m/s, EAS]: the FSI cruise case, Ma 0.059 at 320 K (sect. 4.2):
  # 0.059 x sqrt(1.4 x 287.05 x 320) = 21.16 m/s. It meets the 14 CFR 23.335(a) minimum
  # 33 sqrt(W/S) kt (W/S = 1.54 lb/ft^2) = 21.08 m/s.
  v_c_mps: 21.16
  # Design dive speed V_D [m/s, EAS]: 1.40 V_C (14 CFR 23.335(b)(1), normal category) = 29.62.
  v_d_mps: 29.62
  # Derived gust velocity at V_C [m/s, EAS]: 50 ft/s (14 CFR 23.333(c)(1)(i)).
  gust_vc_mps: 15.24
  # Derived gust velocity at V_D [m/s, EAS]: 25 ft/s (14 CFR 23.333(c)(1)(ii)).
  gust_vd_mps: 7.62

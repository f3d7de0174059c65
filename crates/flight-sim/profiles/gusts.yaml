# The flight test of paper section 5, flown by the simulated morphing-wing UAV.
#
# Ground run, take-off with the wing tips stowed, climb, the dragrope release inside a ~0 g
# push-over (the tips deploy unloaded), the elliptical route at 30 deg roll, a pull-up to +2.5 g
# and a push-over to -1 g (section 5: "2.5g maximum forward overload and 1g maximum reverse
# overload"), recovery, approach and landing. About two minutes of flight.
#
# Every field not written here takes its documented default (crate morphwing_flight,
# src/profile.rs): the aircraft of paper Table 1, sea-level ISA, no wind, no sensor noise.
name: default
description: Paper section 5 flight test - release in a 0 g push-over, 30 deg route, +2.5 g, -1 g.

steps:
  - idle: { duration_s: 2.0 }
  - arm
  - idle: { duration_s: 1.0 }
  # Ground run east, rotation at 14 m/s, initial climb at 16 m/s (stowed wing: V_S1 12.8 m/s).
  - takeoff: { heading_deg: 90, rotate_airspeed_m_s: 14, climb_airspeed_m_s: 16, until_height_m: 10 }
  - climb: { altitude_m: 40, airspeed_m_s: 16 }
  - cruise: { airspeed_m_s: 20, duration_s: 3 }
  # Pull up to +20 deg, push over to 0 g, release 0.5 s into the 1.8 s hold, recover level.
  - release: { trigger: auto, airspeed_m_s: 20, n_z: 0.0, hold_s: 1.8, release_after_s: 0.5 }
  - climb: { altitude_m: 40, airspeed_m_s: 20 }
  # The elliptical route: a racetrack with 30 deg bank turns (paper section 5).
  - route: { bank_deg: 30, airspeed_m_s: 20, straight_m: 60, laps: 1, turn: left }
  # The overload flight (paper section 5): +2.5 g, then -1 g, each held 1 s.
  - pull_up: { n_z: 2.5, onset_rate_g_s: 3.0, hold_s: 1.0, entry_airspeed_m_s: 24 }
  - push_over: { n_z: -1.0, onset_rate_g_s: 3.0, hold_s: 1.0 }
  - level_off: { n_max: 2.0, n_min: 0.0, settle_s: 1.0 }
  # Back to the runway: land westwards on the reciprocal of the take-off direction.
  - land: { heading_deg: 270, approach_altitude_m: 30, glide_slope_deg: 7, approach_airspeed_m_s: 15 }

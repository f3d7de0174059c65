# A short version of the paper's section 5 flight test, for the sample bag in bags/ (which must
# stay under 2 MB) and for quick looks: the take-off, the release in a ~0 g push-over, the +2.5 g
# pull-up and the -1 g push-over of profiles/default.yaml, without the elliptical route, with a
# lower climb (35 m) and a straight-in landing ahead on a field 1.15 km east of the take-off
# point instead of the turn back to the runway. About 78 s.
#
# Every field not written here takes its documented default (crate morphwing_flight,
# src/profile.rs). Heights above the take-off point, true airspeeds, angles in degrees.
name: short
description: Short section 5 flight test - release in a 0 g push-over, +2.5 g, -1 g, straight-in landing.

steps:
  - idle: { duration_s: 1.0 }
  - arm
  - idle: { duration_s: 1.0 }
  - takeoff: { heading_deg: 90, rotate_airspeed_m_s: 14, climb_airspeed_m_s: 16, until_height_m: 10 }
  - climb: { altitude_m: 35, airspeed_m_s: 16 }
  - cruise: { airspeed_m_s: 22, duration_s: 2 }
  # As the default profile: |n_z| < 0.2 g around the release, the tips deploy unloaded.
  - release: { trigger: auto, airspeed_m_s: 22, entry_climb_angle_deg: 30, entry_n_max: 1.8, onset_rate_g_s: 4, n_z: 0.0, hold_s: 1.6, release_after_s: 0.5 }
  - climb: { altitude_m: 35, airspeed_m_s: 20 }
  - cruise: { airspeed_m_s: 25, duration_s: 2 }
  # The overload flight (paper section 5): +2.5 g held 0.8 s, straight into -1 g held 0.8 s.
  - pull_up: { n_z: 2.5, onset_rate_g_s: 4.0, hold_s: 0.8, entry_airspeed_m_s: 25 }
  - push_over: { n_z: -1.0, onset_rate_g_s: 4.0, hold_s: 0.8 }
  - level_off: { n_max: 2.0, n_min: 0.0, settle_s: 1.0 }
  # Straight ahead: the glide from 20 m at 6 deg (about 190 m) ends on the field.
  - land: { heading_deg: 90, approach_altitude_m: 20, glide_slope_deg: 6, approach_airspeed_m_s: 15, intercept_m: 50, touchdown_east_m: 1150 }

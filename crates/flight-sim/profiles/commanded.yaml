# The default flight test, but the vehicle waits for the operator's release command: at the
# release step it holds a left orbit (ArduPlane LOITER) until MAV_CMD_DO_GRIPPER (param1 1,
# param2 0) arrives, then flies the ~0 g push-over and releases inside it. Without a command
# within 120 s it goes on with the wing stowed.
#
#
# Ground run, take-off with the wing tips stowed, climb, the dragrope release inside a ~0 g
# push-over (the tips deploy unloaded), the elliptical route at 30 deg roll, a pull-up to +2.5 g
# and a push-over to -1 g (section 5: "2.5g maximum forward overload and 1g maximum reverse
# overload"), recovery, approach and landing. About 130 s from the first step to the stop.
#
# Every field not written here takes its documented default (crate morphwing_flight,
# src/profile.rs): the aircraft of paper Table 1, sea-level ISA, no wind, no sensor noise.
# Heights are above the runway (home), airspeeds true airspeeds, angles in degrees.
name: commanded
description: The default flight test with the wing release on command (MAV_CMD_DO_GRIPPER) instead of automatic.

steps:
  - idle: { duration_s: 1.0 }
  - arm
  - idle: { duration_s: 1.0 }
  # Ground run east, rotation at 14 m/s, initial climb at 16 m/s (stowed wing: V_S1 12.8 m/s).
  - takeoff: { heading_deg: 90, rotate_airspeed_m_s: 14, climb_airspeed_m_s: 16, until_height_m: 10 }
  - climb: { altitude_m: 50, airspeed_m_s: 16 }
  - cruise: { airspeed_m_s: 22, duration_s: 2 }
  # Release: pull up to +30 deg, push over to 0 g (4 g/s), hold 1.6 s, release 0.5 s into the
  # hold. |n_z| < 0.2 g for 1.7 s: 0.55 s before the release, 1.15 s after it for the ~0.5 s
  # deployment. The ballistic arc is then recovered at up to 2 g (about 15 m lost).
  - release: { trigger: command, airspeed_m_s: 22, entry_climb_angle_deg: 30, entry_n_max: 1.8, onset_rate_g_s: 4, n_z: 0.0, hold_s: 1.6, release_after_s: 0.5 }
  - climb: { altitude_m: 45, airspeed_m_s: 20 }
  # The elliptical route: a racetrack of 30 deg bank turns (paper section 5) and 50 m straights;
  # one and a half laps, so that it ends heading back towards the runway.
  - route: { bank_deg: 30, airspeed_m_s: 20, straight_m: 50, laps: 1.5, turn: left }
  - cruise: { airspeed_m_s: 25, duration_s: 2 }
  # The overload flight (paper section 5): +2.5 g held 0.8 s, straight into -1 g held 0.8 s.
  - pull_up: { n_z: 2.5, onset_rate_g_s: 4.0, hold_s: 0.8, entry_airspeed_m_s: 25 }
  - push_over: { n_z: -1.0, onset_rate_g_s: 4.0, hold_s: 0.8 }
  - level_off: { n_max: 2.0, n_min: 0.0, settle_s: 1.0 }
  # Land westwards (the reciprocal of the take-off). The glide path aims 40 m east of home so
  # that the flare's float ends near home.
  - land: { heading_deg: 270, approach_altitude_m: 25, glide_slope_deg: 6, approach_airspeed_m_s: 15, intercept_m: 50, touchdown_east_m: 40 }

//! Load factor from body-frame accelerometer readings.
//!
//! An accelerometer measures specific force (acceleration minus gravity). A level,
//! unaccelerated aircraft reads +1 g upward: `+g0` on the z axis of body FLU (REP-103
//! `base_link`, z up) and `-g0` on the z axis of body FRD (the MAVLink/autopilot frame, z down).
//! The load factor is the body-normal specific force over standard gravity, `+1` in level flight:
//! `n_z = a_z,FLU / g0 = -a_z,FRD / g0` (../shared/reference/mavlink.md, "Load factor from a
//! body-frame accelerometer"; structural-loads.md, "Definitions").

/// Standard gravity g0 \[m/s^2\] (CGPM 1901; ISO 80000-3), the unit "g" of every load factor here.
pub const G0: f64 = 9.80665;

/// Load factor \[g\] from the z specific force in body FLU \[m/s^2\]
/// (`sensor_msgs/Imu.linear_acceleration.z` in `base_link`, as MAVROS publishes it).
#[must_use]
pub fn n_z_from_flu(a_z_mps2: f64) -> f64 {
    a_z_mps2 / G0
}

/// Load factor \[g\] from the z specific force in body FRD \[m/s^2\]
/// (MAVLink `HIGHRES_IMU.zacc`, which is m/s^2 in FRD).
#[must_use]
pub fn n_z_from_frd(a_z_mps2: f64) -> f64 {
    -a_z_mps2 / G0
}

/// Load factor \[g\] from the z specific force in body FRD in milli-g
/// (MAVLink `SCALED_IMU*.zacc` \[mG\], and ArduPilot's `RAW_IMU.zacc`, which ArduPilot fills in
/// milli-g too: `accel.z * 1000 / GRAVITY_MSS` in `GCS_MAVLINK::send_raw_imu`, with
/// GRAVITY_MSS = 9.80665). `zacc = -1000` in level flight gives `n_z = 1`. Other autopilots may
/// fill `RAW_IMU` with raw sensor counts: use their `SCALED_IMU` or `HIGHRES_IMU` instead.
#[must_use]
pub fn n_z_from_milli_g_frd(zacc_mg: f64) -> f64 {
    -zacc_mg / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn level_flight_is_one_g_in_every_convention() {
        assert_eq!(n_z_from_flu(G0), 1.0);
        assert_eq!(n_z_from_frd(-G0), 1.0);
        assert_eq!(n_z_from_milli_g_frd(-1000.0), 1.0);
    }

    #[test]
    fn pull_up_and_push_over_signs() {
        // 2.5 g pull-up: FRD z reads -2.5 g0, SCALED_IMU zacc -2500 mG.
        assert!((n_z_from_frd(-2.5 * G0) - 2.5).abs() < 1e-15);
        assert_eq!(n_z_from_milli_g_frd(-2500.0), 2.5);
        // -1 g push-over (inverted load): FLU z reads -g0.
        assert_eq!(n_z_from_flu(-G0), -1.0);
        assert_eq!(n_z_from_milli_g_frd(1000.0), -1.0);
    }
}

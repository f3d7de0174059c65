//! Frames and conversions.
//!
//! Conventions (REP-103): the world frame is local ENU (x east, y north, z up) with its origin at
//! the home point on the ground; the body frame is FLU (x forward, y left, z up). MAVLink uses
//! NED and FRD; the conversions to those are here and are the only place they are named.

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// ENU -> NED vector conversion: (x, y, z) -> (y, x, -z).
pub fn enu_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// Body FLU -> body FRD vector conversion: (x, y, z) -> (x, -y, -z).
pub fn flu_to_frd(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.x, -v.y, -v.z)
}

/// The rotation body FRD -> world NED for an attitude given as body FLU -> world ENU.
pub fn ned_frd_from_enu_flu(r_enu_flu: &Rotation3<f64>) -> Rotation3<f64> {
    let enu_to_ned = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let frd_to_flu = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    Rotation3::from_matrix_unchecked(enu_to_ned * r_enu_flu.matrix() * frd_to_flu)
}

/// Euler angles (roll, pitch, yaw), rad, of the rotation body FRD -> world NED in the aerospace
/// Z-Y-X convention (as MAVLink ATTITUDE sends them); yaw in (-pi, pi], 0 = north, positive east.
pub fn euler_ned_frd(r_enu_flu: &Rotation3<f64>) -> (f64, f64, f64) {
    ned_frd_from_enu_flu(r_enu_flu).euler_angles()
}

/// Quaternion body FRD -> world NED (w, x, y, z as MAVLink ATTITUDE_QUATERNION sends it).
pub fn quaternion_ned_frd(r_enu_flu: &Rotation3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_rotation_matrix(&ned_frd_from_enu_flu(r_enu_flu))
}

/// WGS-84 semi-major axis, m.
const WGS84_A: f64 = 6_378_137.0;
/// WGS-84 first eccentricity squared.
const WGS84_E2: f64 = 6.694_379_990_14e-3;

/// A geodetic position: latitude and longitude in radians, altitude in metres above mean sea level.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Geodetic {
    /// Latitude, rad (WGS-84).
    pub lat: f64,
    /// Longitude, rad (WGS-84).
    pub lon: f64,
    /// Altitude above mean sea level, m.
    pub alt_amsl: f64,
}

/// Local tangent-plane (ENU, metres from `home`) to geodetic, with the WGS-84 radii of curvature
/// at the home latitude. Accurate to centimetres within the few kilometres the flight test covers.
pub fn enu_to_geodetic(home: &Geodetic, enu: &Vector3<f64>) -> Geodetic {
    let s = home.lat.sin();
    let w = (1.0 - WGS84_E2 * s * s).sqrt();
    let r_meridian = WGS84_A * (1.0 - WGS84_E2) / (w * w * w);
    let r_normal = WGS84_A / w;
    Geodetic {
        lat: home.lat + enu.y / (r_meridian + home.alt_amsl),
        lon: home.lon + enu.x / ((r_normal + home.alt_amsl) * home.lat.cos()),
        alt_amsl: home.alt_amsl + enu.z,
    }
}

/// Wraps an angle to (-pi, pi], rad.
pub fn wrap_pi(a: f64) -> f64 {
    let mut x = a % std::f64::consts::TAU;
    if x > std::f64::consts::PI {
        x -= std::f64::consts::TAU;
    } else if x <= -std::f64::consts::PI {
        x += std::f64::consts::TAU;
    }
    x
}

/// Compass heading (rad, 0 = north, positive towards east, [0, 2 pi)) of an ENU horizontal vector.
pub fn compass_heading(east: f64, north: f64) -> f64 {
    east.atan2(north).rem_euclid(std::f64::consts::TAU)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    #[test]
    fn level_flight_east_is_yaw_90_degrees() {
        // Body FLU aligned with ENU: nose east, left wing north, up.
        let (roll, pitch, yaw) = euler_ned_frd(&Rotation3::identity());
        assert!(roll.abs() < 1e-12 && pitch.abs() < 1e-12);
        assert!((yaw - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn right_wing_down_is_positive_roll() {
        // Rotate about body x (FLU) by +30 deg: the left wing (y) goes up.
        let r = Rotation3::from_axis_angle(&Vector3::x_axis(), 30f64.to_radians());
        let (roll, _, _) = euler_ned_frd(&r);
        assert!((roll - 30f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn nose_up_is_positive_pitch() {
        // Rotate about body y (FLU, left) by -10 deg: the nose goes up.
        let r = Rotation3::from_axis_angle(&Vector3::y_axis(), -10f64.to_radians());
        let (_, pitch, _) = euler_ned_frd(&r);
        assert!((pitch - 10f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn one_kilometre_north_is_about_nine_millidegrees() {
        let home = Geodetic {
            lat: 45f64.to_radians(),
            lon: 0.0,
            alt_amsl: 0.0,
        };
        let g = enu_to_geodetic(&home, &Vector3::new(0.0, 1000.0, 0.0));
        // 1 deg of latitude at 45 deg is 111 132 m.
        assert!(((g.lat - home.lat).to_degrees() - 1000.0 / 111_132.0).abs() < 1e-6);
    }
}

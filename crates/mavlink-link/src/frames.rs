//! Frame conversions exactly as MAVROS does them (mavros `src/lib/ftf_frame_conversions.cpp`,
//! `include/mavros/frame_tf.hpp`).
//!
//! - `quaternion_from_rpy(r, p, y)` = Rz(y) * Ry(p) * Rx(r) (Eigen AngleAxis product, ZYX).
//! - Orientation published: `q_enu_baselink = NED_ENU_Q * q_ned_aircraft * AIRCRAFT_BASELINK_Q`,
//!   with `NED_ENU_Q = quaternion_from_rpy(pi, 0, pi/2)` and
//!   `AIRCRAFT_BASELINK_Q = quaternion_from_rpy(pi, 0, 0)`.
//! - Body vectors aircraft (FRD) -> base_link (FLU): (x, y, z) -> (x, -y, -z).
//! - World vectors NED -> ENU: (x, y, z) -> (y, x, -z).
//!
//! Quaternions are (w, x, y, z), Hamilton convention, as Eigen and MAVLink.

use std::f64::consts::{FRAC_PI_2, PI};

/// A quaternion (w, x, y, z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat {
    /// Scalar part.
    pub w: f64,
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

impl std::ops::Mul for Quat {
    type Output = Quat;

    /// Hamilton product `self * o`.
    fn mul(self, o: Quat) -> Quat {
        Quat {
            w: self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z,
            x: self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
            y: self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
            z: self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
        }
    }
}

impl Quat {
    fn axis_angle(axis: usize, angle: f64) -> Quat {
        let (s, c) = (angle / 2.0).sin_cos();
        match axis {
            0 => Quat {
                w: c,
                x: s,
                y: 0.0,
                z: 0.0,
            },
            1 => Quat {
                w: c,
                x: 0.0,
                y: s,
                z: 0.0,
            },
            _ => Quat {
                w: c,
                x: 0.0,
                y: 0.0,
                z: s,
            },
        }
    }
}

/// MAVROS `quaternion_from_rpy`: Rz(yaw) * Ry(pitch) * Rx(roll) [rad].
pub fn quaternion_from_rpy(roll: f64, pitch: f64, yaw: f64) -> Quat {
    Quat::axis_angle(2, yaw) * Quat::axis_angle(1, pitch) * Quat::axis_angle(0, roll)
}

/// MAVROS `NED_ENU_Q`.
pub fn ned_enu_q() -> Quat {
    quaternion_from_rpy(PI, 0.0, FRAC_PI_2)
}

/// MAVROS `AIRCRAFT_BASELINK_Q`.
pub fn aircraft_baselink_q() -> Quat {
    quaternion_from_rpy(PI, 0.0, 0.0)
}

/// Orientation of the aircraft (FRD) in NED -> orientation of base_link (FLU) in ENU, as
/// MAVROS `transform_orientation_aircraft_baselink(transform_orientation_ned_enu(q))`.
pub fn ned_aircraft_to_enu_baselink(q: Quat) -> Quat {
    ned_enu_q() * q * aircraft_baselink_q()
}

/// Body vector FRD -> FLU.
pub fn frd_to_flu(v: [f64; 3]) -> [f64; 3] {
    [v[0], -v[1], -v[2]]
}

/// World vector NED -> ENU.
pub fn ned_to_enu(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Quat, b: Quat) -> bool {
        // q and -q are the same rotation.
        let d1 = (a.w - b.w).abs() + (a.x - b.x).abs() + (a.y - b.y).abs() + (a.z - b.z).abs();
        let d2 = (a.w + b.w).abs() + (a.x + b.x).abs() + (a.y + b.y).abs() + (a.z + b.z).abs();
        d1.min(d2) < 1e-12
    }

    #[test]
    fn level_north_is_yaw_90_in_enu() {
        // Level, nose north (NED yaw 0) = ENU yaw +90 deg (nose along +y).
        let q = ned_aircraft_to_enu_baselink(quaternion_from_rpy(0.0, 0.0, 0.0));
        assert!(close(q, quaternion_from_rpy(0.0, 0.0, FRAC_PI_2)), "{q:?}");
        // Nose east (NED yaw 90) = ENU yaw 0.
        let q = ned_aircraft_to_enu_baselink(quaternion_from_rpy(0.0, 0.0, FRAC_PI_2));
        assert!(close(q, quaternion_from_rpy(0.0, 0.0, 0.0)), "{q:?}");
        // Right wing down (NED roll +) = FLU roll +? FRD roll +x right-wing-down is a positive
        // rotation about x forward in both frames: ENU/FLU roll stays +.
        let q = ned_aircraft_to_enu_baselink(quaternion_from_rpy(0.3, 0.0, FRAC_PI_2));
        assert!(close(q, quaternion_from_rpy(0.3, 0.0, 0.0)), "{q:?}");
        // Nose up (NED pitch +) = FLU pitch - (y axis flipped).
        let q = ned_aircraft_to_enu_baselink(quaternion_from_rpy(0.0, 0.2, FRAC_PI_2));
        assert!(close(q, quaternion_from_rpy(0.0, -0.2, 0.0)), "{q:?}");
    }
}

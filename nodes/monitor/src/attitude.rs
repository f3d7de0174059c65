//! Attitude in the aircraft convention from a REP-103 orientation quaternion.
//!
//! `sensor_msgs/Imu.orientation` (as MAVROS and the bridge publish it) is the rotation of the
//! body frame `base_link` (FLU: x forward, y left, z up) relative to the world frame ENU (x east,
//! y north, z up). Flight-test engineers read attitude in the aircraft convention instead: the
//! Tait-Bryan angles (yaw, pitch, roll; z-y'-x'') of the body FRD frame relative to NED, i.e.
//! roll positive right wing down, pitch positive nose up, heading clockwise from north.
//!
//! With `R` the FLU-to-ENU rotation matrix of the quaternion, the FRD-to-NED rotation is
//! `R_ned_frd = T * R * F`, with `T` the ENU-to-NED axis swap `(x, y, z) -> (y, x, -z)` and `F`
//! the FRD-to-FLU flip `(x, y, z) -> (x, -y, -z)` (../shared/reference/mavlink.md, "Frames").
//! The angles are then `roll = atan2(R32, R33)`, `pitch = -asin(R31)`, `yaw = atan2(R21, R11)`
//! of `R_ned_frd`.

use std::f64::consts::TAU;

/// Attitude in the aircraft convention [rad].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attitude {
    /// Roll [rad], positive right wing down, -pi .. pi.
    pub roll: f64,
    /// Pitch [rad], positive nose up, -pi/2 .. pi/2.
    pub pitch: f64,
    /// Heading (yaw) [rad], clockwise from north seen from above, 0 .. 2 pi.
    pub heading: f64,
}

/// The aircraft-convention attitude of a FLU-in-ENU orientation quaternion `(w, x, y, z)`
/// (Hamilton). The quaternion is normalised first; `None` if it is zero or not finite (the
/// orientation is unknown, e.g. an all-zero `sensor_msgs/Imu.orientation`).
pub fn from_enu_flu_quaternion(w: f64, x: f64, y: f64, z: f64) -> Option<Attitude> {
    let n = (w * w + x * x + y * y + z * z).sqrt();
    if !n.is_finite() || n < 1e-9 {
        return None;
    }
    let (w, x, y, z) = (w / n, x / n, y / n, z / n);
    // Rotation matrix of the quaternion (body FLU -> world ENU), row-major.
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    // R_ned_frd = T r F: rows of T pick (y, x, -z) of ENU; columns of F are (x, -y, -z).
    let t_rows = [r[1], r[0], [-r[2][0], -r[2][1], -r[2][2]]];
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        m[i][0] = t_rows[i][0];
        m[i][1] = -t_rows[i][1];
        m[i][2] = -t_rows[i][2];
    }
    let roll = m[2][1].atan2(m[2][2]);
    let pitch = (-m[2][0]).clamp(-1.0, 1.0).asin();
    let yaw = m[1][0].atan2(m[0][0]);
    Some(Attitude {
        roll,
        pitch,
        heading: yaw.rem_euclid(TAU),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use morphwing_mavlink::frames::{ned_aircraft_to_enu_baselink, quaternion_from_rpy};
    use std::f64::consts::{FRAC_PI_2, PI};

    fn att(roll: f64, pitch: f64, yaw: f64) -> Attitude {
        // The MAVROS conversion of the bridge (morphwing_mavlink::frames), independent of ours.
        let q = ned_aircraft_to_enu_baselink(quaternion_from_rpy(roll, pitch, yaw));
        from_enu_flu_quaternion(q.w, q.x, q.y, q.z).expect("unit quaternion")
    }

    fn ang_close(a: f64, b: f64) -> bool {
        let d = (a - b).rem_euclid(TAU);
        d.min(TAU - d) < 1e-9
    }

    #[test]
    fn level_cardinal_headings() {
        for (yaw, hdg) in [
            (0.0, 0.0),
            (FRAC_PI_2, FRAC_PI_2),
            (PI, PI),
            (-FRAC_PI_2, 1.5 * PI),
        ] {
            let a = att(0.0, 0.0, yaw);
            assert!(a.roll.abs() < 1e-9 && a.pitch.abs() < 1e-9, "{a:?}");
            assert!(ang_close(a.heading, hdg), "yaw {yaw}: {a:?}");
            assert!((0.0..TAU).contains(&a.heading));
        }
    }

    #[test]
    fn signs_follow_the_aircraft_convention() {
        // Right wing down = positive roll, nose up = positive pitch, whatever the heading.
        for yaw in [0.0, 0.7, 2.0, -2.5] {
            let a = att(0.3, 0.0, yaw);
            assert!((a.roll - 0.3).abs() < 1e-9, "{a:?}");
            let a = att(0.0, 0.2, yaw);
            assert!((a.pitch - 0.2).abs() < 1e-9, "{a:?}");
            assert!(ang_close(a.heading, yaw));
        }
    }

    #[test]
    fn round_trip_through_the_mavros_conversion() {
        let mut k = 0;
        for r in [-2.8, -1.0, -0.1, 0.0, 0.4, 1.2, 3.0] {
            for p in [-1.4, -0.6, 0.0, 0.3, 1.1] {
                for y in [-3.0, -1.3, 0.0, 0.9, 2.2, 3.1] {
                    let a = att(r, p, y);
                    assert!((a.roll - r).abs() < 1e-9, "{r} {p} {y}: {a:?}");
                    assert!((a.pitch - p).abs() < 1e-9, "{r} {p} {y}: {a:?}");
                    assert!(ang_close(a.heading, y), "{r} {p} {y}: {a:?}");
                    k += 1;
                }
            }
        }
        assert_eq!(k, 210);
    }

    #[test]
    fn enu_flu_identity_is_nose_east() {
        // FLU aligned with ENU: nose east (heading 90 deg), level.
        let a = from_enu_flu_quaternion(1.0, 0.0, 0.0, 0.0).expect("identity");
        assert!(ang_close(a.heading, FRAC_PI_2), "{a:?}");
        assert!(a.roll.abs() < 1e-12 && a.pitch.abs() < 1e-12);
    }

    #[test]
    fn unknown_orientation() {
        assert_eq!(from_enu_flu_quaternion(0.0, 0.0, 0.0, 0.0), None);
        assert_eq!(from_enu_flu_quaternion(f64::NAN, 0.0, 0.0, 1.0), None);
        // Not normalised: scaled quaternions give the same attitude.
        let a = from_enu_flu_quaternion(2.0, 0.0, 0.0, 0.0).expect("scaled");
        assert!(ang_close(a.heading, FRAC_PI_2));
    }
}

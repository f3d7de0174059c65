//! Flight mode names from HEARTBEAT, as MAVROS's `uas_stringify.cpp` (ArduPlane, ArduCopter,
//! PX4), with the modes ArduPilot added since (ArduPlane 13, 22-26, ArduCopter 21-29, named as
//! pymavlink/MAVProxy name them) and the QuadPlane / helicopter vehicle types mapped to their
//! firmware. ArduPlane mode 14 is AVOID_ADSB (ArduPlane `mode.h`, pymavlink), not MAVROS's
//! outdated "LAND".

/// MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.
pub const MODE_FLAG_CUSTOM_MODE_ENABLED: u8 = 1;
/// MAV_MODE_FLAG_GUIDED_ENABLED.
pub const MODE_FLAG_GUIDED_ENABLED: u8 = 8;
/// MAV_MODE_FLAG_SAFETY_ARMED.
pub const MODE_FLAG_SAFETY_ARMED: u8 = 128;
/// MAV_AUTOPILOT_ARDUPILOTMEGA.
pub const AUTOPILOT_ARDUPILOT: u8 = 3;
/// MAV_AUTOPILOT_PX4.
pub const AUTOPILOT_PX4: u8 = 12;

fn arduplane(m: u32) -> Option<&'static str> {
    Some(match m {
        0 => "MANUAL",
        1 => "CIRCLE",
        2 => "STABILIZE",
        3 => "TRAINING",
        4 => "ACRO",
        5 => "FBWA",
        6 => "FBWB",
        7 => "CRUISE",
        8 => "AUTOTUNE",
        10 => "AUTO",
        11 => "RTL",
        12 => "LOITER",
        13 => "TAKEOFF",
        14 => "AVOID_ADSB",
        15 => "GUIDED",
        16 => "INITIALISING",
        17 => "QSTABILIZE",
        18 => "QHOVER",
        19 => "QLOITER",
        20 => "QLAND",
        21 => "QRTL",
        22 => "QAUTOTUNE",
        23 => "QACRO",
        24 => "THERMAL",
        25 => "LOITERALTQLAND",
        26 => "AUTOLAND",
        _ => return None,
    })
}

fn arducopter(m: u32) -> Option<&'static str> {
    Some(match m {
        0 => "STABILIZE",
        1 => "ACRO",
        2 => "ALT_HOLD",
        3 => "AUTO",
        4 => "GUIDED",
        5 => "LOITER",
        6 => "RTL",
        7 => "CIRCLE",
        8 => "POSITION",
        9 => "LAND",
        10 => "OF_LOITER",
        11 => "DRIFT",
        13 => "SPORT",
        14 => "FLIP",
        15 => "AUTOTUNE",
        16 => "POSHOLD",
        17 => "BRAKE",
        18 => "THROW",
        19 => "AVOID_ADSB",
        20 => "GUIDED_NOGPS",
        21 => "SMART_RTL",
        22 => "FLOWHOLD",
        23 => "FOLLOW",
        24 => "ZIGZAG",
        25 => "SYSTEMID",
        26 => "AUTOROTATE",
        27 => "AUTO_RTL",
        28 => "TURTLE",
        29 => "RATE_ACRO",
        _ => return None,
    })
}

fn px4(custom_mode: u32) -> Option<&'static str> {
    // union px4_custom_mode { struct { uint16 reserved; uint8 main_mode; uint8 sub_mode; } }
    let main = (custom_mode >> 16) & 0xFF;
    let sub = (custom_mode >> 24) & 0xFF;
    Some(match (main, if main == 4 { sub } else { 0 }) {
        (1, _) => "MANUAL",
        (2, _) => "ALTCTL",
        (3, _) => "POSCTL",
        (5, _) => "ACRO",
        (6, _) => "OFFBOARD",
        (7, _) => "STABILIZED",
        (8, _) => "RATTITUDE",
        (4, 1) => "AUTO.READY",
        (4, 2) => "AUTO.TAKEOFF",
        (4, 3) => "AUTO.LOITER",
        (4, 4) => "AUTO.MISSION",
        (4, 5) => "AUTO.RTL",
        (4, 6) => "AUTO.LAND",
        (4, 7) => "AUTO.RTGS",
        (4, 8) => "AUTO.FOLLOW_TARGET",
        (4, 9) => "AUTO.PRECLAND",
        _ => return None,
    })
}

/// Which ArduPilot firmware a MAV_TYPE runs.
fn ardupilot_table(mav_type: u8) -> Option<fn(u32) -> Option<&'static str>> {
    match mav_type {
        // FIXED_WING; VTOL_TAILSITTER_DUOROTOR, _QUADROTOR, VTOL_TILTROTOR, VTOL_FIXEDROTOR,
        // VTOL_TAILSITTER, VTOL_TILTWING (ArduPlane QuadPlane reports these)
        1 | 19..=25 => Some(arduplane),
        // QUADROTOR, COAXIAL, HELICOPTER, HEXAROTOR, OCTOROTOR, TRICOPTER, DODECAROTOR, DECAROTOR
        2 | 3 | 4 | 13 | 14 | 15 | 29 | 35 => Some(arducopter),
        _ => None,
    }
}

/// Mode name for a HEARTBEAT. Without MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: `MODE(0xNN)` of the
/// base mode, as MAVROS. Unknown custom modes: `CUSTOM(<n>)`.
pub fn mode_name(autopilot: u8, mav_type: u8, base_mode: u8, custom_mode: u32) -> String {
    if base_mode & MODE_FLAG_CUSTOM_MODE_ENABLED == 0 {
        return format!("MODE(0x{base_mode:02X})");
    }
    let name = match autopilot {
        AUTOPILOT_ARDUPILOT => ardupilot_table(mav_type).and_then(|t| t(custom_mode)),
        AUTOPILOT_PX4 => px4(custom_mode),
        _ => None,
    };
    match name {
        Some(n) => n.to_string(),
        None => format!("CUSTOM({custom_mode})"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        assert_eq!(mode_name(3, 1, 1, 10), "AUTO");
        assert_eq!(mode_name(3, 1, 1, 5), "FBWA");
        assert_eq!(mode_name(3, 20, 1, 19), "QLOITER");
        assert_eq!(mode_name(3, 2, 1, 5), "LOITER");
        assert_eq!(mode_name(12, 1, 1, 4 << 16 | 4 << 24), "AUTO.MISSION");
        assert_eq!(mode_name(12, 1, 1, 6 << 16), "OFFBOARD");
        assert_eq!(mode_name(3, 1, 1, 99), "CUSTOM(99)");
        assert_eq!(mode_name(3, 1, 0x80, 0), "MODE(0x80)");
    }
}

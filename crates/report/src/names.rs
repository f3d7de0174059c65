//! MAVLink enum names for the report (mavlink/mavlink `message_definitions/v1.0/common.xml`,
//! `MAV_TYPE` and `MAV_AUTOPILOT`, without their prefixes, as pymavlink and MAVProxy print them).

/// `MAV_TYPE` name of a HEARTBEAT `type` value (`UNKNOWN(<n>)` for values common.xml lacks).
pub fn mav_type_name(t: u8) -> String {
    const NAMES: [&str; 44] = [
        "GENERIC",
        "FIXED_WING",
        "QUADROTOR",
        "COAXIAL",
        "HELICOPTER",
        "ANTENNA_TRACKER",
        "GCS",
        "AIRSHIP",
        "FREE_BALLOON",
        "ROCKET",
        "GROUND_ROVER",
        "SURFACE_BOAT",
        "SUBMARINE",
        "HEXAROTOR",
        "OCTOROTOR",
        "TRICOPTER",
        "FLAPPING_WING",
        "KITE",
        "ONBOARD_CONTROLLER",
        "VTOL_TAILSITTER_DUOROTOR",
        "VTOL_TAILSITTER_QUADROTOR",
        "VTOL_TILTROTOR",
        "VTOL_FIXEDROTOR",
        "VTOL_TAILSITTER",
        "VTOL_TILTWING",
        "VTOL_RESERVED5",
        "GIMBAL",
        "ADSB",
        "PARAFOIL",
        "DODECAROTOR",
        "CAMERA",
        "CHARGING_STATION",
        "FLARM",
        "SERVO",
        "ODID",
        "DECAROTOR",
        "BATTERY",
        "PARACHUTE",
        "LOG",
        "OSD",
        "IMU",
        "GPS",
        "WINCH",
        "GENERIC_MULTIROTOR",
    ];
    NAMES
        .get(usize::from(t))
        .map_or_else(|| format!("UNKNOWN({t})"), |s| (*s).to_string())
}

/// `MAV_AUTOPILOT` name of a HEARTBEAT `autopilot` value (`UNKNOWN(<n>)` beyond common.xml).
pub fn mav_autopilot_name(a: u8) -> String {
    const NAMES: [&str; 21] = [
        "GENERIC",
        "RESERVED",
        "SLUGS",
        "ARDUPILOTMEGA",
        "OPENPILOT",
        "GENERIC_WAYPOINTS_ONLY",
        "GENERIC_WAYPOINTS_AND_SIMPLE_NAVIGATION_ONLY",
        "GENERIC_MISSION_FULL",
        "INVALID",
        "PPZ",
        "UDB",
        "FP",
        "PX4",
        "SMACCMPILOT",
        "AUTOQUAD",
        "ARMAZILA",
        "AEROB",
        "ASLUAV",
        "SMARTAP",
        "AIRRAILS",
        "REFLEX",
    ];
    NAMES
        .get(usize::from(a))
        .map_or_else(|| format!("UNKNOWN({a})"), |s| (*s).to_string())
}

/// `YYYY-MM-DDTHH:MM:SS.mmmZ` (UTC) of ns since the Unix epoch.
pub fn utc_iso(ns: i64) -> String {
    let secs = ns.div_euclid(1_000_000_000);
    let ms = ns.rem_euclid(1_000_000_000) / 1_000_000;
    let days = secs.div_euclid(86_400);
    let sod = secs.rem_euclid(86_400);
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{ms:03}Z",
        sod / 3600,
        (sod % 3600) / 60,
        sod % 60
    )
}

/// Gregorian (year, month, day) of days since 1970-01-01 (H. Hinnant's `civil_from_days`).
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (if m <= 2 { y + 1 } else { y }, m, d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_dates() {
        assert_eq!(mav_type_name(1), "FIXED_WING");
        assert_eq!(mav_type_name(21), "VTOL_TILTROTOR");
        assert_eq!(mav_type_name(200), "UNKNOWN(200)");
        assert_eq!(mav_autopilot_name(3), "ARDUPILOTMEGA");
        assert_eq!(mav_autopilot_name(12), "PX4");
        assert_eq!(utc_iso(0), "1970-01-01T00:00:00.000Z");
        // 2024-02-29T12:34:56.789Z
        assert_eq!(
            utc_iso(1_709_210_096_789_000_000),
            "2024-02-29T12:34:56.789Z"
        );
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
    }
}

//! Human-readable names of MAVLink enumerations and message ids, and time formatting.

use morphwing_mavlink::dialect;

/// MAV_TYPE name without its prefix (`FIXED_WING`), or the number in brackets.
pub fn vehicle_type(v: u8) -> String {
    dialect::mav_type_name(v).unwrap_or_else(|| format!("MAV_TYPE({v})"))
}

/// MAV_AUTOPILOT name without its prefix (`ARDUPILOTMEGA`), or the number in brackets.
pub fn autopilot(v: u8) -> String {
    dialect::mav_autopilot_name(v).unwrap_or_else(|| format!("MAV_AUTOPILOT({v})"))
}

/// MAV_STATE name without its prefix (`ACTIVE`), or the number in brackets.
pub fn system_status(v: u8) -> String {
    dialect::mav_state_name(v).unwrap_or_else(|| format!("MAV_STATE({v})"))
}

/// The ardupilotmega dialect's name of message id `id` (`ATTITUDE`), or `#id` if unknown.
pub fn message(id: u32) -> String {
    dialect::msg_name(id).map_or_else(|| format!("#{id}"), str::to_string)
}

/// MAV_SEVERITY name (`NOTICE`).
pub fn severity(v: u8) -> &'static str {
    match v {
        0 => "EMERGENCY",
        1 => "ALERT",
        2 => "CRITICAL",
        3 => "ERROR",
        4 => "WARNING",
        5 => "NOTICE",
        6 => "INFO",
        7 => "DEBUG",
        _ => "SEVERITY?",
    }
}

/// `WingDeploymentState.phase` name.
pub fn wing_phase(p: u8) -> String {
    match p {
        0 => "STOWED".into(),
        1 => "DEPLOYING".into(),
        2 => "DEPLOYED_LOCKED".into(),
        3 => "FAULT".into(),
        n => format!("PHASE({n})"),
    }
}

/// `LoadFactor.status` name.
pub fn load_status(s: u8) -> String {
    match s {
        0 => "OK".into(),
        1 => "WARNING".into(),
        2 => "LIMIT_EXCEEDED".into(),
        3 => "ULTIMATE_EXCEEDED".into(),
        n => format!("STATUS({n})"),
    }
}

/// `OverloadEvent.kind` name.
pub fn event_kind(k: u8) -> String {
    match k {
        1 => "WARNING".into(),
        2 => "LIMIT_EXCEEDED".into(),
        3 => "ULTIMATE_EXCEEDED".into(),
        4 => "CRITICAL".into(),
        n => format!("KIND({n})"),
    }
}

pub use morphwing_msgs::time::utc_iso;

/// UTC time of day `HH:MM:SS` of `ns` [ns since the Unix epoch].
pub fn utc_hms(ns: i64) -> String {
    let secs = ns.div_euclid(1_000_000_000).rem_euclid(86_400);
    format!(
        "{:02}:{:02}:{:02}",
        secs / 3600,
        (secs / 60) % 60,
        secs % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enum_names() {
        assert_eq!(vehicle_type(1), "FIXED_WING");
        assert_eq!(vehicle_type(6), "GCS");
        assert_eq!(vehicle_type(250), "MAV_TYPE(250)");
        assert_eq!(autopilot(3), "ARDUPILOTMEGA");
        assert_eq!(autopilot(12), "PX4");
        assert_eq!(system_status(4), "ACTIVE");
        assert_eq!(system_status(3), "STANDBY");
    }

    #[test]
    fn message_names() {
        assert_eq!(message(0), "HEARTBEAT");
        assert_eq!(message(30), "ATTITUDE");
        assert_eq!(message(74), "VFR_HUD");
        assert_eq!(message(105), "HIGHRES_IMU");
        assert_eq!(message(9_999_999), "#9999999");
    }

    #[test]
    fn utc_times() {
        assert_eq!(utc_iso(0), "1970-01-01T00:00:00.000Z");
        // 2000-02-29 12:34:56.789 UTC = 951827696.789 s.
        assert_eq!(utc_iso(951_827_696_789_000_000), "2000-02-29T12:34:56.789Z");
        // 2024-12-31 23:59:59.999
        assert_eq!(
            utc_iso(1_735_689_599_999_000_000),
            "2024-12-31T23:59:59.999Z"
        );
        assert_eq!(utc_hms(951_827_696_789_000_000), "12:34:56");
        assert_eq!(utc_iso(-1_000_000), "1969-12-31T23:59:59.999Z");
    }
}

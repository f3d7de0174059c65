//! Human-readable names of MAVLink enumerations and message ids, and time formatting.

use std::collections::HashMap;
use std::sync::OnceLock;

use mavlink::Message;
use morphwing_mavlink::MavMessage;
use morphwing_mavlink::ardupilotmega::{MavAutopilot, MavState, MavType};
use num_traits::FromPrimitive;

fn strip(debug: String, prefix: &str) -> String {
    debug
        .strip_prefix(prefix)
        .map(str::to_string)
        .unwrap_or(debug)
}

/// MAV_TYPE name without its prefix (`FIXED_WING`), or the number in brackets.
pub fn vehicle_type(v: u8) -> String {
    match MavType::from_u8(v) {
        Some(t) => strip(format!("{t:?}"), "MAV_TYPE_"),
        None => format!("MAV_TYPE({v})"),
    }
}

/// MAV_AUTOPILOT name without its prefix (`ARDUPILOTMEGA`), or the number in brackets.
pub fn autopilot(v: u8) -> String {
    match MavAutopilot::from_u8(v) {
        Some(t) => strip(format!("{t:?}"), "MAV_AUTOPILOT_"),
        None => format!("MAV_AUTOPILOT({v})"),
    }
}

/// MAV_STATE name without its prefix (`ACTIVE`), or the number in brackets.
pub fn system_status(v: u8) -> String {
    match MavState::from_u8(v) {
        Some(t) => strip(format!("{t:?}"), "MAV_STATE_"),
        None => format!("MAV_STATE({v})"),
    }
}

/// The ardupilotmega dialect's name of message id `id` (`ATTITUDE`), or `#id` if unknown.
pub fn message(id: u32) -> String {
    static NAMES: OnceLock<std::sync::Mutex<HashMap<u32, String>>> = OnceLock::new();
    let names = NAMES.get_or_init(Default::default);
    let mut g = match names.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    };
    g.entry(id)
        .or_insert_with(|| match MavMessage::default_message_from_id(id) {
            Some(m) => m.message_name().to_string(),
            None => format!("#{id}"),
        })
        .clone()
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

/// Civil date (year, month, day) of a day count since 1970-01-01 (H. Hinnant's algorithm).
fn civil_from_days(z: i64) -> (i64, u32, u32) {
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

/// ISO 8601 UTC time with milliseconds of `ns` [ns since the Unix epoch], e.g.
/// `2026-05-01T04:00:00.123Z`.
pub fn utc_iso(ns: i64) -> String {
    let ms = ns.div_euclid(1_000_000);
    let (secs, ms) = (ms.div_euclid(1000), ms.rem_euclid(1000));
    let (days, sod) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}.{ms:03}Z",
        sod / 3600,
        (sod / 60) % 60,
        sod % 60
    )
}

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

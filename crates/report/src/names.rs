//! MAVLink enum names for the report (`MAV_TYPE` and `MAV_AUTOPILOT` of the ardupilotmega
//! dialect, without their prefixes, as pymavlink and MAVProxy print them) and UTC times.

/// `MAV_TYPE` name of a HEARTBEAT `type` value (`UNKNOWN(<n>)` for values the dialect lacks).
pub fn mav_type_name(t: u8) -> String {
    morphwing_mavlink::dialect::mav_type_name(t).unwrap_or_else(|| format!("UNKNOWN({t})"))
}

/// `MAV_AUTOPILOT` name of a HEARTBEAT `autopilot` value (`UNKNOWN(<n>)` beyond the dialect).
pub fn mav_autopilot_name(a: u8) -> String {
    morphwing_mavlink::dialect::mav_autopilot_name(a).unwrap_or_else(|| format!("UNKNOWN({a})"))
}

pub use morphwing_msgs::time::{civil_from_days, utc_iso};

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

//! The message set the link understands: the `ardupilotmega` dialect of rust-mavlink (which
//! includes `common`, `minimal` and the other dialects ArduPilot includes).
//!
//! For every known message id this module keeps the CRC_EXTRA byte, the MAVLink 1 payload length
//! (the fields before any extension) and the full MAVLink 2 payload length (with extensions),
//! derived once from rust-mavlink's generated serializers.

use std::sync::OnceLock;

pub use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavlinkVersion, Message};
use num_traits::FromPrimitive;

/// Highest message id the lookup table covers directly. The ardupilotmega dialect's largest id is
/// 52001; MAVLink 2 ids above this are looked up as unknown.
const TABLE_LEN: usize = 1 << 16;

/// What the dialect says about one message id.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MsgInfo {
    /// CRC_EXTRA seed byte of the message definition.
    pub crc_extra: u8,
    /// Payload length without extension fields (the MAVLink 1 length) [bytes].
    pub min_len: u8,
    /// Payload length with every extension field (the largest MAVLink 2 length) [bytes].
    pub max_len: u8,
}

struct Table {
    info: Vec<Option<MsgInfo>>,
    names: Vec<Option<&'static str>>,
}

fn table() -> &'static Table {
    static TABLE: OnceLock<Table> = OnceLock::new();
    TABLE.get_or_init(|| {
        let mut info = vec![None; TABLE_LEN];
        let mut names = vec![None; TABLE_LEN];
        for id in 0..TABLE_LEN as u32 {
            let Some(msg) = MavMessage::default_message_from_id(id) else {
                continue;
            };
            // MAVLink 1 serialization writes the base fields only and returns their length.
            let mut buf = [0u8; 256];
            let min_len = msg.ser(MavlinkVersion::V1, &mut buf);
            // MAVLink 2 serialization writes every field, then reports a length with trailing
            // zeros trimmed. The written extent is found by serializing into two buffers with
            // different fill bytes: the first index where they differ was not written.
            let mut a = [0xAAu8; 256];
            let mut b = [0x55u8; 256];
            msg.ser(MavlinkVersion::V2, &mut a);
            msg.ser(MavlinkVersion::V2, &mut b);
            let max_len = a.iter().zip(b.iter()).take_while(|(x, y)| x == y).count();
            info[id as usize] = Some(MsgInfo {
                crc_extra: MavMessage::extra_crc(id),
                min_len: min_len.min(255) as u8,
                max_len: max_len.clamp(min_len, 255) as u8,
            });
            names[id as usize] = Some(msg.message_name());
        }
        Table { info, names }
    })
}

/// Dialect information for `msgid`, or `None` when the dialect does not know it.
#[inline]
pub fn msg_info(msgid: u32) -> Option<MsgInfo> {
    table().info.get(msgid as usize).copied().flatten()
}

/// Message name (e.g. "ATTITUDE") for a known message id.
pub fn msg_name(msgid: u32) -> Option<&'static str> {
    table().names.get(msgid as usize).copied().flatten()
}

/// Message id of a message name, e.g. `msg_id("HEARTBEAT") == Some(0)`.
pub fn msg_id(name: &str) -> Option<u32> {
    MavMessage::message_id_from_name(name)
}

fn strip(debug: String, prefix: &str) -> String {
    debug
        .strip_prefix(prefix)
        .map(str::to_string)
        .unwrap_or(debug)
}

/// The dialect's MAV_TYPE name of a HEARTBEAT `type` without its prefix (`FIXED_WING`).
pub fn mav_type_name(v: u8) -> Option<String> {
    crate::ardupilotmega::MavType::from_u8(v).map(|t| strip(format!("{t:?}"), "MAV_TYPE_"))
}

/// The dialect's MAV_AUTOPILOT name without its prefix (`ARDUPILOTMEGA`).
pub fn mav_autopilot_name(v: u8) -> Option<String> {
    crate::ardupilotmega::MavAutopilot::from_u8(v)
        .map(|t| strip(format!("{t:?}"), "MAV_AUTOPILOT_"))
}

/// The dialect's MAV_STATE name without its prefix (`ACTIVE`).
pub fn mav_state_name(v: u8) -> Option<String> {
    crate::ardupilotmega::MavState::from_u8(v).map(|t| strip(format!("{t:?}"), "MAV_STATE_"))
}

/// Number of message ids the dialect knows.
pub fn known_count() -> usize {
    table().info.iter().filter(|i| i.is_some()).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_and_crc_extras_match_the_mavlink_definitions() {
        // Values of the MAVLink C headers (MAVLINK_MSG_ID_xxx_CRC / _MIN_LEN / _LEN).
        let hb = msg_info(0).unwrap();
        assert_eq!((hb.crc_extra, hb.min_len, hb.max_len), (50, 9, 9));
        let att = msg_info(30).unwrap();
        assert_eq!((att.crc_extra, att.min_len, att.max_len), (39, 28, 28));
        // ATTITUDE_QUATERNION has the repr_offset_q extension (4 floats).
        let aq = msg_info(31).unwrap();
        assert_eq!((aq.crc_extra, aq.min_len, aq.max_len), (246, 32, 48));
        // SYS_STATUS: 31 base bytes, 43 with the onboard_control_sensors_*_extended extensions.
        let ss = msg_info(1).unwrap();
        assert_eq!((ss.crc_extra, ss.min_len, ss.max_len), (124, 31, 43));
        // COMMAND_LONG 33 bytes, COMMAND_ACK 3 base + extensions (progress, result_param2,
        // target_system, target_component) = 10.
        assert_eq!(msg_info(76).unwrap().min_len, 33);
        let ack = msg_info(77).unwrap();
        assert_eq!((ack.crc_extra, ack.min_len, ack.max_len), (143, 3, 10));
        // ArduPilot specific: RADIO (166) and an unknown id.
        assert!(msg_info(166).is_some());
        assert!(msg_info(65000).is_none());
        assert!(msg_info(1 << 20).is_none());
        assert_eq!(msg_name(30), Some("ATTITUDE"));
        assert_eq!(msg_id("VFR_HUD"), Some(74));
        assert!(known_count() > 200);
    }
}

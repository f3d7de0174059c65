//! What the bridge sends on its own: its HEARTBEAT (1 Hz, as an onboard computer) and the
//! stream-rate requests made on connect.
#![allow(deprecated)] // REQUEST_DATA_STREAM: deprecated, but still what older ArduPilot understands

use mavlink::dialects::ardupilotmega::{
    COMMAND_LONG_DATA, HEARTBEAT_DATA, MavAutopilot, MavCmd, MavDataStream, MavModeFlag, MavState,
    MavType, REQUEST_DATA_STREAM_DATA,
};

use crate::dialect::MavMessage;

/// Our component id: MAV_COMP_ID_ONBOARD_COMPUTER, as MAVROS.
pub const ONBOARD_COMPUTER_COMPID: u8 = 191;
/// Interval of our HEARTBEAT [s] (MAVLink heartbeat protocol: 1 Hz).
pub const HEARTBEAT_PERIOD: f64 = 1.0;

/// Our HEARTBEAT: MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID (not an autopilot),
/// MAV_STATE_ACTIVE.
pub fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// The message rates the bridge asks for [Hz], per message id.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StreamRates {
    /// (message id, rate [Hz]).
    pub messages: Vec<(u32, f64)>,
}

impl Default for StreamRates {
    /// Defaults (no source gives them; reasoning): attitude and IMU at 50 Hz to resolve the load
    /// peaks of the wing deployment and gusts for the loads monitor (a 20 ms sample spacing
    /// resolves a 10 Hz structural response); position and air data at 10 Hz, as ArduPilot's
    /// default SRx_POSITION/EXTRA2 of a fast telemetry link; GPS and battery status at 2 Hz;
    /// SYSTEM_TIME at 1 Hz for the time reference.
    fn default() -> Self {
        StreamRates {
            messages: vec![
                (30, 50.0),  // ATTITUDE
                (26, 50.0),  // SCALED_IMU
                (105, 50.0), // HIGHRES_IMU (PX4)
                (33, 10.0),  // GLOBAL_POSITION_INT
                (74, 10.0),  // VFR_HUD
                (24, 2.0),   // GPS_RAW_INT
                (1, 2.0),    // SYS_STATUS
                (2, 1.0),    // SYSTEM_TIME
            ],
        }
    }
}

/// MAV_CMD_SET_MESSAGE_INTERVAL (511) for each message: param1 = message id, param2 = interval
/// [us].
pub fn set_message_interval_commands(
    target_system: u8,
    target_component: u8,
    rates: &StreamRates,
) -> Vec<MavMessage> {
    rates
        .messages
        .iter()
        .map(|&(id, hz)| {
            let interval_us = if hz > 0.0 { 1e6 / hz } else { -1.0 };
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: id as f32,
                param2: interval_us as f32,
                param3: 0.0,
                param4: 0.0,
                param5: 0.0,
                param6: 0.0,
                param7: 0.0,
                command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                target_system,
                target_component,
                confirmation: 0,
            })
        })
        .collect()
}

/// REQUEST_DATA_STREAM for ArduPilot versions without SET_MESSAGE_INTERVAL, grouping the
/// messages into ArduPilot's streams: RAW_SENSORS (1: RAW_IMU, SCALED_IMU2), EXTENDED_STATUS
/// (2: SYS_STATUS, GPS_RAW_INT), POSITION (6: GLOBAL_POSITION_INT), EXTRA1 (10: ATTITUDE),
/// EXTRA2 (11: VFR_HUD), EXTRA3 (12: SYSTEM_TIME ...). Each stream gets the highest rate
/// requested for one of its messages.
pub fn request_data_stream_messages(
    target_system: u8,
    target_component: u8,
    rates: &StreamRates,
) -> Vec<MavMessage> {
    use MavDataStream::*;
    let stream_of = |id: u32| match id {
        26 | 27 | 105 | 116 => Some(MAV_DATA_STREAM_RAW_SENSORS),
        1 | 24 | 62 | 42 => Some(MAV_DATA_STREAM_EXTENDED_STATUS),
        33 | 32 => Some(MAV_DATA_STREAM_POSITION),
        30 | 31 => Some(MAV_DATA_STREAM_EXTRA1),
        74 => Some(MAV_DATA_STREAM_EXTRA2),
        2 | 178 => Some(MAV_DATA_STREAM_EXTRA3),
        _ => None,
    };
    let mut streams: Vec<(MavDataStream, f64)> = Vec::new();
    for &(id, hz) in &rates.messages {
        if let Some(s) = stream_of(id) {
            match streams.iter_mut().find(|(x, _)| *x == s) {
                Some(e) => e.1 = e.1.max(hz),
                None => streams.push((s, hz)),
            }
        }
    }
    streams
        .into_iter()
        .map(|(stream, hz)| {
            MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
                req_message_rate: hz.round().clamp(1.0, 65535.0) as u16,
                target_system,
                target_component,
                req_stream_id: stream,
                start_stop: 1,
            })
        })
        .collect()
}

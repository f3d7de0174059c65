//! The wing protocol agreed with the (simulated) vehicle, and the MAVLink command protocol with
//! retries (<https://mavlink.io/en/services/command.html>).
//!
//! - Deploy: COMMAND_LONG MAV_CMD_DO_GRIPPER (211), param1 = 1 (gripper instance 1: the
//!   dragrope release), param2 = 0 (GRIPPER_ACTION_RELEASE). The vehicle answers COMMAND_ACK:
//!   MAV_RESULT_ACCEPTED when the wing was stowed, MAV_RESULT_DENIED when already released.
//! - Release announcement: NAMED_VALUE_INT name "WING_REL", value 1, time_boot_ms = the release
//!   instant, at the release and again every second for 5 s, plus STATUSTEXT (NOTICE)
//!   "Wing released". The converter emits `/wing/release` once per release (same
//!   time_boot_ms = same release).

use std::time::Duration;

use mavlink::dialects::ardupilotmega::{COMMAND_LONG_DATA, MavCmd, MavResult};
use tokio::sync::{broadcast, mpsc};

use crate::dialect::MavMessage;
use crate::frame::RawFrame;

/// NAMED_VALUE_INT name of the release announcement.
pub const RELEASE_NAME: &str = "WING_REL";
/// STATUSTEXT of the release announcement.
pub const RELEASE_TEXT: &str = "Wing released";
/// Gripper instance of the dragrope release (param1 of MAV_CMD_DO_GRIPPER).
pub const DRAGROPE_GRIPPER: f32 = 1.0;
/// GRIPPER_ACTION_RELEASE (param2).
pub const GRIPPER_ACTION_RELEASE: f32 = 0.0;
/// MAV_RESULT_ACCEPTED.
pub const RESULT_ACCEPTED: u8 = 0;
/// MAV_RESULT_DENIED.
pub const RESULT_DENIED: u8 = 2;
/// MAV_RESULT_IN_PROGRESS: the vehicle works on it; wait without resending.
pub const RESULT_IN_PROGRESS: u8 = 5;

/// A COMMAND_LONG to send.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandLong {
    /// Target system.
    pub target_system: u8,
    /// Target component.
    pub target_component: u8,
    /// The command.
    pub command: MavCmd,
    /// param1 .. param7.
    pub params: [f32; 7],
}

impl CommandLong {
    /// The wing deploy command for (`sysid`, `compid`).
    pub fn deploy_wing(target_system: u8, target_component: u8) -> CommandLong {
        CommandLong {
            target_system,
            target_component,
            command: MavCmd::MAV_CMD_DO_GRIPPER,
            params: [
                DRAGROPE_GRIPPER,
                GRIPPER_ACTION_RELEASE,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
        }
    }

    /// The message, with `confirmation` (0 for the first transmission, +1 per retry).
    pub fn message(&self, confirmation: u8) -> MavMessage {
        let p = self.params;
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: self.command,
            target_system: self.target_system,
            target_component: self.target_component,
            confirmation,
        })
    }
}

/// A COMMAND_ACK received.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandAck {
    /// Command id acknowledged.
    pub command: u32,
    /// MAV_RESULT.
    pub result: u8,
    /// Progress [%] for MAV_RESULT_IN_PROGRESS.
    pub progress: u8,
    /// result_param2.
    pub result_param2: i32,
    /// Who the ACK is for (0 = not set by the sender).
    pub target_system: u8,
    /// Component the ACK is for.
    pub target_component: u8,
    /// Sender system.
    pub sysid: u8,
    /// Sender component.
    pub compid: u8,
}

/// The COMMAND_ACK in `frame`, if it is one.
pub fn command_ack(frame: &RawFrame) -> Option<CommandAck> {
    if frame.msgid() != 77 {
        return None;
    }
    match frame.decode() {
        Ok(MavMessage::COMMAND_ACK(a)) => Some(CommandAck {
            command: a.command as u32,
            result: a.result as u8,
            progress: a.progress,
            result_param2: a.result_param2,
            target_system: a.target_system,
            target_component: a.target_component,
            sysid: frame.sysid(),
            compid: frame.compid(),
        }),
        _ => None,
    }
}

/// Name of a MAV_RESULT.
pub fn result_name(result: u8) -> &'static str {
    match result {
        0 => "ACCEPTED",
        1 => "TEMPORARILY_REJECTED",
        2 => "DENIED",
        3 => "UNSUPPORTED",
        4 => "FAILED",
        5 => "IN_PROGRESS",
        6 => "CANCELLED",
        7 => "COMMAND_LONG_ONLY",
        8 => "COMMAND_INT_ONLY",
        9 => "COMMAND_UNSUPPORTED_MAV_FRAME",
        _ => "UNKNOWN",
    }
}

/// Retries and timeout of the command protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetryPolicy {
    /// Wait for the ACK after each transmission [s]. Default 1.5 s: the MAVLink command protocol
    /// suggests about 1 s; a little more covers a 57.6 kbit/s telemetry radio under load.
    pub ack_timeout: f64,
    /// Transmissions after the first. Default 3 (4 in all), as QGroundControl does.
    pub retries: u32,
    /// With MAV_RESULT_IN_PROGRESS, keep waiting this long for the final ACK [s]. Default 10 s.
    pub in_progress_timeout: f64,
}

impl Default for RetryPolicy {
    fn default() -> Self {
        RetryPolicy {
            ack_timeout: 1.5,
            retries: 3,
            in_progress_timeout: 10.0,
        }
    }
}

/// Why a command got no final answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    /// No ACK after every transmission.
    #[error(
        "no COMMAND_ACK for command {command} from {sysid}/{compid} after {attempts} transmissions ({timeout} s each)"
    )]
    Timeout {
        /// Command id.
        command: u32,
        /// Sender system id.
        sysid: u8,
        /// Sender component id.
        compid: u8,
        /// Transmissions made.
        attempts: u32,
        /// ACK timeout per transmission [s].
        timeout: f64,
    },
    /// The link is gone.
    #[error("link closed while sending command {0}")]
    LinkClosed(u32),
}

/// Sends `cmd` and waits for its COMMAND_ACK, resending with `confirmation` incremented on each
/// retry, as the MAVLink command protocol says. `encode` turns a message into a frame (our
/// identity, sequence, signing); `out` takes the frame bytes to send; `acks` delivers every COMMAND_ACK
/// received. Returns the final ACK (any result, ACCEPTED or not: the caller decides).
pub async fn send_command(
    cmd: &CommandLong,
    policy: RetryPolicy,
    mut encode: impl FnMut(&MavMessage) -> RawFrame,
    out: &mpsc::Sender<Vec<u8>>,
    acks: &mut broadcast::Receiver<CommandAck>,
) -> Result<CommandAck, CommandError> {
    let id = cmd.command as u32;
    let matches = |a: &CommandAck| {
        a.command == id
            && a.sysid == cmd.target_system
            && (cmd.target_component == 0 || a.compid == cmd.target_component)
    };
    let attempts = policy.retries + 1;
    for attempt in 0..attempts {
        let frame = encode(&cmd.message(attempt.min(255) as u8));
        out.send(frame.bytes().to_vec())
            .await
            .map_err(|_| CommandError::LinkClosed(id))?;
        tracing::debug!(command = id, attempt, "COMMAND_LONG sent");
        let mut deadline =
            tokio::time::Instant::now() + Duration::from_secs_f64(policy.ack_timeout);
        loop {
            let ack = match tokio::time::timeout_at(deadline, acks.recv()).await {
                Err(_) => break, // timeout: resend
                Ok(Err(broadcast::error::RecvError::Closed)) => {
                    return Err(CommandError::LinkClosed(id));
                }
                Ok(Err(broadcast::error::RecvError::Lagged(_))) => continue,
                Ok(Ok(a)) => a,
            };
            if !matches(&ack) {
                continue;
            }
            if ack.result == RESULT_IN_PROGRESS {
                deadline = tokio::time::Instant::now()
                    + Duration::from_secs_f64(policy.in_progress_timeout);
                continue;
            }
            tracing::info!(
                command = id,
                result = result_name(ack.result),
                attempt,
                "COMMAND_ACK"
            );
            return Ok(ack);
        }
    }
    Err(CommandError::Timeout {
        command: id,
        sysid: cmd.target_system,
        compid: cmd.target_component,
        attempts,
        timeout: policy.ack_timeout,
    })
}

/// Is `result` MAV_RESULT_ACCEPTED (for std_srvs/Trigger `success`)?
pub fn accepted(ack: &CommandAck) -> bool {
    ack.result == RESULT_ACCEPTED
}

#[allow(dead_code)]
fn _result_enum_is_u8(r: MavResult) -> u8 {
    r as u8
}

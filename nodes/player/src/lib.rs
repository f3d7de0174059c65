//! Bag replay, inspection and conversion: `morphwing play`, `morphwing info`, `morphwing convert`.
//!
//! - [`run_play`]: the `morphwing_player` node plays rosbag2 bags (ours, rosbag2's own, with or
//!   without metadata.yaml, split, compressed, single `.mcap` files, crashed or damaged ones)
//!   into ROS 2 as raw CDR with the recorded type names, paced by log time at `--rate`, with
//!   rosbag2's player QoS rule, latched topics re-sent at every start point, `/clock`, keyboard
//!   controls in a terminal and the services `~/pause`, `~/resume`, `~/set_rate`, `~/seek`,
//!   `~/play_next` (see [`play`]).
//! - [`run_info`]: `ros2 bag info` for bags ([`info`]).
//! - [`run_convert`]: `.tlog` to a bag with the live bridge's conversion, and a bag's
//!   `/uav/mavlink/from` back to a byte-exact `.tlog` ([`convert`]).
//!
//! The engine ([`engine`]) is independent of ROS: it paces any [`engine::Sink`].
//! Times are ns since the Unix epoch (bag log time) unless stated; durations in seconds.

pub mod convert;
pub mod engine;
pub mod info;
pub mod keyboard;
pub mod play;
pub mod qos;
pub mod select;
pub mod source;
pub mod timeline;

use std::path::PathBuf;

pub use convert::{ConvertArgs, run_convert};
pub use info::{InfoArgs, run_info};
pub use play::{PlayArgs, run_play};

/// Errors of the player and tools. Each names what was wrong and where.
#[derive(Debug, thiserror::Error)]
pub enum PlayerError {
    /// A bag could not be opened or read (names the file and byte offset).
    #[error(transparent)]
    Bag(#[from] morphwing_bag::BagError),
    /// A tlog could not be read (names the file and byte offset).
    #[error(transparent)]
    Tlog(#[from] morphwing_mavlink::tlog::TlogError),
    /// ROS 2 plumbing (domain, names, DDS).
    #[error(transparent)]
    Ros(#[from] morphwing_ros::RosError),
    /// A file operation failed.
    #[error("{}: {op}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done.
        op: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A bad option or argument.
    #[error("{what}: {problem}")]
    Invalid {
        /// The option or argument.
        what: String,
        /// What was wrong.
        problem: String,
    },
    /// The input was damaged: everything valid was played / reported / converted, and this
    /// lists what was not.
    #[error("{input}: {} problem(s) in the input; everything valid was {done}. {}", problems.len(), summarize(problems))]
    Damaged {
        /// The input.
        input: String,
        /// What happened with the valid part ("played", "converted", "reported").
        done: String,
        /// The problems (file, byte offset, what).
        problems: Vec<String>,
    },
    /// A message could not be decoded.
    #[error("{}: topic {topic}, message at log time {log_time_ns} ns: {problem}", path.display())]
    Decode {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's log time, ns.
        log_time_ns: u64,
        /// What was wrong.
        problem: String,
    },
    /// Something that should not happen (a thread died).
    #[error("internal error: {0}")]
    Internal(String),
}

fn summarize(p: &[String]) -> String {
    match p {
        [] => String::new(),
        [one] => one.clone(),
        [first, rest @ ..] => format!("First: {first} (and {} more)", rest.len()),
    }
}

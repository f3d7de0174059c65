//! rosbag2-compatible MCAP bags: crash-safe writer, streaming reader, recovery, inspection: no ROS.
//!
//! - [`BagWriter`] writes bag directories as ROS 2 Jazzy's rosbag2 does (MCAP profile `ros2`,
//!   CDR messages, `ros2msg` schemas, `offered_qos_profiles` channel metadata, the `rosbag2`
//!   metadata record, `metadata.yaml` v9), and bounds what a crash can lose to the flush interval.
//! - [`BagReader`] opens a bag directory (with or without `metadata.yaml`, split files,
//!   metadata v4..v9), a single `.mcap` file, or a crashed/damaged bag, and streams messages in
//!   log-time order across files in constant memory, yielding every valid message before an error.
//! - [`recover()`] rebuilds fully indexed files and `metadata.yaml` from what is on disk.
//! - [`BagInfo`] is `ros2 bag info`, as text or JSON.
//! - [`qos`] holds QoS profiles with rosbag2's YAML forms and its player/recorder QoS rules.
//!
//! Times are nanoseconds since the Unix epoch (`u64` in MCAP records, `i64` in rosbag2 metadata);
//! sizes are bytes.

pub mod definitions;
pub mod error;
pub mod info;
pub mod mcap;
pub mod metadata;
pub mod qos;
pub mod reader;
pub mod recover;
pub mod threaded;
pub mod writer;
pub mod yaml;

pub use error::{BagError, Result};
pub use info::BagInfo;
pub use metadata::{BagMetadata, FileInformation, TopicInformation, TopicMetadata};
pub use qos::QosProfile;
pub use reader::{BagMessage, BagReader, MessageFilter, MessageIter, TopicSummary};
pub use recover::{RecoveryReport, recover};
pub use threaded::ThreadedWriter;
pub use writer::{
    BagSummary, BagWriter, Compression, Schema, TopicInfo, WriterOptions, WriterStats,
};

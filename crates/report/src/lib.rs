//! Flight-test reports from bags, `.mcap` files and MAVLink `.tlog`s: loads against the
//! structural limits, the wing deployment, the vehicle and the link health; as JSON, Markdown
//! and SVG. No ROS.
//!
//! # For other crates
//!
//! **The loads pipeline** — [`LoadsProcessor`] — is the one place where ROS messages become
//! load factors and overload events. The live recorder, `morphwing report` and `morphwing
//! convert` (tlog -> bag adds `/loads/*`) all call it, so the same data gives the same
//! `LoadFactor`/`OverloadEvent` messages. Its API is small and meant to stay:
//!
//! ```
//! use morphwing_report::{LoadsProcessor, LoadsTopics};
//! use morphwing_loads::Limits;
//! # fn write(_: &str, _: u64, _: i64, _: &[u8]) {}
//! let mut p = LoadsProcessor::new(Limits::paper(), None); // or with_topics(limits, filter, LoadsTopics {..})
//! for (topic, type_name, definition) in p.output_topics() { /* add them to the bag */ }
//! # let (topic, type_name, log_time_ns, cdr) = ("/uav/imu/data", "sensor_msgs/msg/Imu", 0u64, vec![0u8; 4]);
//! // For each message in log-time order (non-input topics are ignored; Err = undecodable, skip it):
//! if let Ok(outs) = p.push_cdr(topic, type_name, log_time_ns, &cdr) {
//!     for o in outs {
//!         // o.topic, o.type_name(), o.stamp_ns (publish_time), o.to_cdr()
//!         write(&o.topic, log_time_ns, o.stamp_ns, &o.to_cdr().unwrap_or_default());
//!     }
//! }
//! // Already decoded messages: p.push_imu(&imu), p.push_airdata(&a), p.push_lock_status(&l).
//! for o in p.finish() { /* the closing events of episodes still open at the end */ }
//! ```
//!
//! Write the outputs with the log time of the input message that produced them (that is what
//! the recorder does), and their `stamp_ns` as publish time.
//!
//! **Reports** — [`ReportBuilder`] streams any message source: `push(topic, type_name,
//! log_time_ns, &cdr)` in log-time order, then `finish(&OutputPaths)` writes `report.json`,
//! `report.md`, `load_factor.svg`, `vn_diagram.svg` and `deployment.svg` and returns the
//! [`FlightReport`] (with [`FlightReport::text_summary`] for a terminal). [`report_path`] does
//! it for a bag directory, a single `.mcap` or a `.tlog` (the tlog through the bridge's own
//! offline conversion, `morphwing_mavlink::offline::convert_tlog`). [`ReportArgs`] +
//! [`run_report`] are `morphwing report PATH [--json] [--filter ...] [--limits FILE]
//! [--plots DIR] [--out DIR]`.
//!
//! Units: SI (m, s, rad, J, Pa); load factors in g (g0 = 9.80665 m/s^2); body frame FLU
//! (REP-103). Times: log times in ns since the Unix epoch; loads times in seconds after `t0`
//! (the first IMU sample's stamp, see [`loads`]); deployment times in seconds after release.

pub mod builder;
pub mod deployment;
pub mod error;
pub mod loads;
pub mod markdown;
pub mod names;
pub mod source;

pub use builder::{
    FlightReport, LinkInfo, OutputPaths, Problem, ReportBuilder, ReportOptions, SourceInfo,
    VehicleInfo,
};
pub use deployment::{DeploymentSummary, DeploymentTracker, UnitSummary};
pub use error::{ReportError, Result};
pub use loads::{LoadsCounters, LoadsMsg, LoadsOutput, LoadsProcessor, LoadsTopics};
pub use source::{
    InputKind, LoadsArgs, ReportArgs, TlogOptions, TopicArgs, detect, feed_bag, feed_tlog,
    report_path, run_report,
};

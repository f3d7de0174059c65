//! The one loads pipeline: decoded ROS messages in, `morphwing_msgs/LoadFactor` and
//! `morphwing_msgs/OverloadEvent` out. The live recorder, the offline report and `morphwing
//! convert` all run this, so the same data gives the same messages, events and figures.
//!
//! Inputs (topic names configurable in [`LoadsTopics`]):
//! - `sensor_msgs/msg/Imu` (default `/uav/imu/data`): one load-factor sample per message,
//!   `n_z = linear_acceleration.z / g0` (body FLU, REP-103; g0 = 9.80665 m/s^2), at the header
//!   stamp. A message whose `linear_acceleration_covariance[0]` is -1 carries no acceleration
//!   (sensor_msgs/Imu: "-1 ... no estimate"; the MAVLink bridge sends that before it has seen a
//!   raw IMU frame) and is skipped, as is a non-finite one.
//! - `morphwing_msgs/msg/Airdata` (default `/uav/airdata`): the airspeed attached to later
//!   samples (taken as the equivalent airspeed: indicated and equivalent airspeed agree to well
//!   under 1 % at this aircraft's speeds and altitudes).
//! - `morphwing_msgs/msg/LockStatus` (default `/wing/lock_status`): `WingState { released,
//!   all_locked }`, applied to the samples after it.
//!
//! Times. The loads library works in seconds (f64). To keep nanosecond exactness over a whole
//! flight, sample times are taken relative to `t0` = the header stamp of the first accepted IMU
//! sample ([`LoadsProcessor::t0_ns`]); every time in the report is seconds after `t0`, and every
//! time in the output messages is `t0` plus that offset, rounded to the nanosecond.
//!
//! Output stamps: a `LoadFactor` carries the IMU sample's header (stamp and frame); an
//! `OverloadEvent` is stamped with the time of the sample at which it was emitted (its opening
//! or closing sample; the last sample for episodes closed by [`LoadsProcessor::finish`]), so
//! that a replay or an offline run gives identical messages.

use std::sync::Arc;

use morphwing_loads::{
    Evaluation, Event, FilterSpec, Limits, LoadAnalysis, LoadReport, LoadSample, WingState,
};
use morphwing_msgs::RosMessage;
use morphwing_msgs::builtin_interfaces::msg::Time;
use morphwing_msgs::msg::{Airdata, LoadFactor, LockStatus, OverloadEvent};
use morphwing_msgs::sensor_msgs::msg::Imu;
use morphwing_msgs::std_msgs::msg::Header;

use crate::error::{ReportError, Result};

/// Default IMU topic: the MAVLink bridge's `imu/data` in its default namespace `/uav` (the
/// topic MAVROS users know as `/mavros/imu/data`).
pub const DEFAULT_IMU_TOPIC: &str = "/uav/imu/data";
/// Default air-data topic (the bridge's `airdata`, from VFR_HUD).
pub const DEFAULT_AIRDATA_TOPIC: &str = "/uav/airdata";
/// Default lock-status topic (wing_deploy_sim, latched).
pub const DEFAULT_LOCK_STATUS_TOPIC: &str = "/wing/lock_status";
/// Default deployment-state topic (wing_deploy_sim).
pub const DEFAULT_DEPLOYMENT_TOPIC: &str = "/wing/deployment_state";
/// Default topic of the published load factor.
pub const DEFAULT_LOAD_FACTOR_TOPIC: &str = "/loads/load_factor";
/// Default topic of the published overload events.
pub const DEFAULT_EVENTS_TOPIC: &str = "/loads/events";

/// Standard gravity g0 \[m/s^2\] (the loads library's value).
pub const G0: f64 = morphwing_loads::G0;

/// Topic names of the loads pipeline.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct LoadsTopics {
    /// `sensor_msgs/msg/Imu` input.
    pub imu: String,
    /// `morphwing_msgs/msg/Airdata` input.
    pub airdata: String,
    /// `morphwing_msgs/msg/LockStatus` input.
    pub lock_status: String,
    /// `morphwing_msgs/msg/LoadFactor` output.
    pub load_factor: String,
    /// `morphwing_msgs/msg/OverloadEvent` output.
    pub events: String,
}

impl Default for LoadsTopics {
    fn default() -> Self {
        LoadsTopics {
            imu: DEFAULT_IMU_TOPIC.into(),
            airdata: DEFAULT_AIRDATA_TOPIC.into(),
            lock_status: DEFAULT_LOCK_STATUS_TOPIC.into(),
            load_factor: DEFAULT_LOAD_FACTOR_TOPIC.into(),
            events: DEFAULT_EVENTS_TOPIC.into(),
        }
    }
}

/// Which input a topic is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadsInput {
    /// The IMU.
    Imu,
    /// The air data.
    Airdata,
    /// The wing lock status.
    LockStatus,
}

impl LoadsInput {
    /// The ROS type the input must have.
    pub fn type_name(self) -> &'static str {
        match self {
            LoadsInput::Imu => Imu::TYPE_NAME,
            LoadsInput::Airdata => Airdata::TYPE_NAME,
            LoadsInput::LockStatus => LockStatus::TYPE_NAME,
        }
    }
}

/// A message the pipeline emits.
#[derive(Debug, Clone, PartialEq)]
pub enum LoadsMsg {
    /// One evaluated sample.
    LoadFactor(Box<LoadFactor>),
    /// The opening or closing of an episode.
    Event(Box<OverloadEvent>),
}

/// A message to publish (and record), with its topic and stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadsOutput {
    /// The output topic (`LoadsTopics::load_factor` or `LoadsTopics::events`).
    pub topic: Arc<str>,
    /// The message's header stamp, ns since the epoch of the samples' clock: use it as the
    /// MCAP `publish_time`.
    pub stamp_ns: i64,
    /// The message.
    pub msg: LoadsMsg,
    /// For events: the loads library's episode (id, kind, times relative to `t0`).
    pub event: Option<Event>,
}

impl LoadsOutput {
    /// The ROS type name.
    pub fn type_name(&self) -> &'static str {
        match &self.msg {
            LoadsMsg::LoadFactor(_) => LoadFactor::TYPE_NAME,
            LoadsMsg::Event(_) => OverloadEvent::TYPE_NAME,
        }
    }

    /// The full `ros2msg` definition (for MCAP schemas).
    pub fn definition(&self) -> &'static str {
        match &self.msg {
            LoadsMsg::LoadFactor(_) => LoadFactor::DEFINITION,
            LoadsMsg::Event(_) => OverloadEvent::DEFINITION,
        }
    }

    /// The CDR bytes (with encapsulation header), as published.
    ///
    /// # Errors
    /// Only for values CDR cannot represent (never for these types in practice).
    pub fn to_cdr(&self) -> Result<Vec<u8>> {
        let r = match &self.msg {
            LoadsMsg::LoadFactor(m) => m.to_cdr(),
            LoadsMsg::Event(m) => m.to_cdr(),
        };
        r.map_err(|e| ReportError::Decode {
            topic: self.topic.to_string(),
            type_name: self.type_name().into(),
            log_time_ns: self.stamp_ns.max(0) as u64,
            message: e.to_string(),
        })
    }
}

/// Counters of the pipeline.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LoadsCounters {
    /// IMU messages seen.
    pub imu_messages: u64,
    /// IMU messages skipped because they carry no acceleration (covariance\[0\] = -1).
    pub imu_without_acceleration: u64,
    /// Samples the monitor rejected (time going backwards, non-finite values).
    pub samples_rejected: u64,
    /// Air-data messages used.
    pub airdata_messages: u64,
    /// Lock-status messages used.
    pub lock_status_messages: u64,
    /// Input messages that did not decode as their type.
    pub decode_errors: u64,
}

/// Logs at most this many rejected samples or decode errors one by one (then only counts).
const MAX_LOGGED_PROBLEMS: u64 = 20;

/// The loads pipeline. See the module documentation.
///
/// ```
/// use morphwing_report::loads::{LoadsProcessor, LoadsMsg};
/// use morphwing_loads::Limits;
/// use morphwing_msgs::sensor_msgs::msg::Imu;
/// use morphwing_msgs::std_msgs::msg::Header;
/// let mut p = LoadsProcessor::new(Limits::paper(), None);
/// let mut imu = Imu { header: Header::new(1_000_000_000, "base_link"), ..Default::default() };
/// imu.linear_acceleration.z = 2.7 * 9.80665;
/// let out = p.push_imu(&imu);
/// assert!(matches!(&out[0].msg, LoadsMsg::LoadFactor(lf) if lf.status == 2));
/// assert_eq!(out.len(), 3); // LoadFactor, then the WARNING and LIMIT_EXCEEDED openings
/// ```
#[derive(Debug, Clone)]
pub struct LoadsProcessor {
    analysis: LoadAnalysis,
    topics: LoadsTopics,
    lf_topic: Arc<str>,
    ev_topic: Arc<str>,
    t0_ns: Option<i64>,
    last_sample_ns: Option<i64>,
    /// Airspeed and wing state seen before the first sample (applied once `t0` is known).
    pending_airspeed: Option<(i64, f64)>,
    pending_wing: Option<(i64, WingState)>,
    counters: LoadsCounters,
}

impl LoadsProcessor {
    /// A pipeline against `limits` (validated: [`Limits::from_yaml_file`] does it), with
    /// `filter` instead of the limits' `monitor.filter` when given, on the default topics.
    pub fn new(limits: Limits, filter: Option<FilterSpec>) -> Self {
        Self::with_topics(limits, filter, LoadsTopics::default())
    }

    /// As [`LoadsProcessor::new`] on the given topics.
    pub fn with_topics(limits: Limits, filter: Option<FilterSpec>, topics: LoadsTopics) -> Self {
        let analysis = match filter {
            Some(f) => LoadAnalysis::with_filter(limits, f),
            None => LoadAnalysis::new(limits),
        };
        LoadsProcessor {
            analysis,
            lf_topic: Arc::from(topics.load_factor.as_str()),
            ev_topic: Arc::from(topics.events.as_str()),
            topics,
            t0_ns: None,
            last_sample_ns: None,
            pending_airspeed: None,
            pending_wing: None,
            counters: LoadsCounters::default(),
        }
    }

    /// The topics.
    pub fn topics(&self) -> &LoadsTopics {
        &self.topics
    }

    /// Which input `topic` is, if any.
    pub fn input(&self, topic: &str) -> Option<LoadsInput> {
        if topic == self.topics.imu {
            Some(LoadsInput::Imu)
        } else if topic == self.topics.airdata {
            Some(LoadsInput::Airdata)
        } else if topic == self.topics.lock_status {
            Some(LoadsInput::LockStatus)
        } else {
            None
        }
    }

    /// The output topics with their types and definitions (to add them to a bag):
    /// `[(load_factor topic, LoadFactor), (events topic, OverloadEvent)]`.
    pub fn output_topics(&self) -> [(&str, &'static str, &'static str); 2] {
        [
            (
                &self.topics.load_factor,
                LoadFactor::TYPE_NAME,
                LoadFactor::DEFINITION,
            ),
            (
                &self.topics.events,
                OverloadEvent::TYPE_NAME,
                OverloadEvent::DEFINITION,
            ),
        ]
    }

    /// Feeds one serialized message. Topics that are not inputs are ignored (empty result).
    ///
    /// # Errors
    /// [`ReportError::Decode`] if an input topic carries another type or a message does not
    /// decode; nothing already accepted is changed, and the pipeline goes on with the next
    /// message.
    pub fn push_cdr(
        &mut self,
        topic: &str,
        type_name: &str,
        log_time_ns: u64,
        cdr: &[u8],
    ) -> Result<Vec<LoadsOutput>> {
        let Some(input) = self.input(topic) else {
            return Ok(Vec::new());
        };
        let err = |message: String| ReportError::Decode {
            topic: topic.to_string(),
            type_name: type_name.to_string(),
            log_time_ns,
            message,
        };
        if !type_name.is_empty() && !same_type(type_name, input.type_name()) {
            self.counters.decode_errors += 1;
            return Err(err(format!(
                "the loads input {topic} must be {}, not {type_name}",
                input.type_name()
            )));
        }
        let decoded = match input {
            LoadsInput::Imu => Imu::from_cdr(cdr).map(|m| self.push_imu(&m)),
            LoadsInput::Airdata => Airdata::from_cdr(cdr).map(|m| {
                self.push_airdata(&m);
                Vec::new()
            }),
            LoadsInput::LockStatus => LockStatus::from_cdr(cdr).map(|m| {
                self.push_lock_status(&m);
                Vec::new()
            }),
        };
        decoded.map_err(|e| {
            self.counters.decode_errors += 1;
            err(e.to_string())
        })
    }

    fn rel_s(&self, ns: i64) -> f64 {
        let t0 = self.t0_ns.unwrap_or(ns);
        (ns - t0) as f64 * 1e-9
    }

    fn abs_time(&self, rel_s: f64) -> Time {
        let t0 = self.t0_ns.unwrap_or(0);
        Time::from_nanos(t0.saturating_add((rel_s * 1e9).round() as i64))
    }

    /// Feeds one IMU message; returns the LoadFactor and any events opened or closed at it.
    pub fn push_imu(&mut self, imu: &Imu) -> Vec<LoadsOutput> {
        self.counters.imu_messages += 1;
        if imu.linear_acceleration_covariance[0] == -1.0 {
            self.counters.imu_without_acceleration += 1;
            return Vec::new();
        }
        let stamp_ns = imu.header.stamp.to_nanos();
        let n_z_raw = imu.linear_acceleration.z / G0;
        if self.t0_ns.is_none() && n_z_raw.is_finite() {
            self.t0_ns = Some(stamp_ns);
            if let Some((t, v)) = self.pending_airspeed.take() {
                let t = self.rel_s(t);
                self.analysis.set_airspeed(t, v);
            }
            if let Some((t, w)) = self.pending_wing.take() {
                let t = self.rel_s(t);
                self.analysis.set_wing_state(t, w);
            }
        }
        let t_s = self.rel_s(stamp_ns);
        let eval = match self.analysis.push(LoadSample {
            t_s,
            n_z_raw,
            airspeed_mps: None,
        }) {
            Ok(e) => e,
            Err(e) => {
                self.counters.samples_rejected += 1;
                if self.counters.samples_rejected <= MAX_LOGGED_PROBLEMS {
                    tracing::warn!("{}: IMU sample stamped {stamp_ns} ns: {e}", self.topics.imu);
                } else if self.counters.samples_rejected == MAX_LOGGED_PROBLEMS + 1 {
                    tracing::warn!(
                        "{}: more samples rejected; counting them without logging",
                        self.topics.imu
                    );
                }
                return Vec::new();
            }
        };
        self.last_sample_ns = Some(stamp_ns);
        let mut out = Vec::with_capacity(1 + eval.events.len());
        out.push(LoadsOutput {
            topic: self.lf_topic.clone(),
            stamp_ns,
            msg: LoadsMsg::LoadFactor(Box::new(load_factor_msg(&eval, &imu.header))),
            event: None,
        });
        for ev in &eval.events {
            out.push(self.event_output(ev, stamp_ns));
        }
        out
    }

    fn event_output(&self, ev: &Event, stamp_ns: i64) -> LoadsOutput {
        let msg = OverloadEvent {
            header: Header {
                stamp: Time::from_nanos(stamp_ns),
                frame_id: "base_link".into(),
            },
            kind: ev.kind.as_u8(),
            description: ev.description.clone(),
            start: self.abs_time(ev.start_s),
            end: self.abs_time(ev.end_s),
            duration: ev.duration_s,
            peak_n_z: ev.peak_n_z,
            peak_time: self.abs_time(ev.peak_time_s),
            limit: ev.limit_g,
            wing_locked: ev.wing_locked == Some(true),
            in_progress: ev.in_progress,
        };
        LoadsOutput {
            topic: self.ev_topic.clone(),
            stamp_ns,
            msg: LoadsMsg::Event(Box::new(msg)),
            event: Some(ev.clone()),
        }
    }

    /// Feeds one air-data message (its airspeed is attached to later samples).
    pub fn push_airdata(&mut self, a: &Airdata) {
        if !a.airspeed.is_finite() {
            return;
        }
        self.counters.airdata_messages += 1;
        let ns = a.header.stamp.to_nanos();
        if self.t0_ns.is_none() {
            self.pending_airspeed = Some((ns, a.airspeed));
        } else {
            let t = self.rel_s(ns);
            self.analysis.set_airspeed(t, a.airspeed);
        }
    }

    /// Feeds one lock-status message (the wing state of later samples).
    pub fn push_lock_status(&mut self, l: &LockStatus) {
        self.counters.lock_status_messages += 1;
        let w = WingState {
            released: l.released,
            all_locked: l.all_locked,
        };
        let ns = l.header.stamp.to_nanos();
        if self.t0_ns.is_none() {
            self.pending_wing = Some((ns, w));
        } else {
            let t = self.rel_s(ns);
            self.analysis.set_wing_state(t, w);
        }
    }

    /// Ends the data: closes the episodes still open at the last sample (`truncated`) and
    /// returns their closing events, stamped with the last sample's time.
    pub fn finish(&mut self) -> Vec<LoadsOutput> {
        let Some(last) = self.last_sample_ns else {
            return Vec::new();
        };
        let t = self.rel_s(last);
        let evs = self.analysis.finish(t);
        evs.iter().map(|e| self.event_output(e, last)).collect()
    }

    /// `t0`: the header stamp of the first accepted sample, ns (None before it).
    pub fn t0_ns(&self) -> Option<i64> {
        self.t0_ns
    }

    /// The counters.
    pub fn counters(&self) -> LoadsCounters {
        self.counters
    }

    /// The analysis (monitor and report so far).
    pub fn analysis(&self) -> &LoadAnalysis {
        &self.analysis
    }

    /// The loads report so far (call [`LoadsProcessor::finish`] first for the final one).
    pub fn report(&self) -> &LoadReport {
        self.analysis.report()
    }
}

/// `pkg/msg/T` and `pkg/T` name the same type.
fn same_type(a: &str, b: &str) -> bool {
    a == b || a.replace("/msg/", "/") == b.replace("/msg/", "/")
}

/// The `LoadFactor` message of an evaluation, with the sample's header.
pub fn load_factor_msg(e: &Evaluation, header: &Header) -> LoadFactor {
    LoadFactor {
        header: header.clone(),
        n_z: e.n_z,
        n_z_raw: e.n_z_raw,
        limit_positive: e.limit_positive,
        limit_negative: e.limit_negative,
        ultimate_positive: e.ultimate_positive,
        ultimate_negative: e.ultimate_negative,
        skeleton_stress: e.skeleton_stress,
        skeleton_allowable: e.skeleton_allowable,
        skin_deflection: e.skin_deflection,
        skin_deflection_allowable: e.skin_deflection_allowable,
        margin_of_safety_load: e.margin_of_safety_load,
        margin_of_safety_skeleton: e.margin_of_safety_skeleton,
        margin_of_safety_skin: e.margin_of_safety_skin,
        margin_of_safety: e.margin_of_safety,
        status: e.status.as_u8(),
        wing_locked: e.wing_locked == Some(true),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use morphwing_msgs::std_msgs::msg::Header;

    fn imu(ns: i64, n: f64) -> Imu {
        let mut m = Imu {
            header: Header::new(ns, "base_link"),
            ..Default::default()
        };
        m.linear_acceleration.z = n * G0;
        m
    }

    #[test]
    fn times_are_exact_relative_to_the_first_sample() {
        let mut p = LoadsProcessor::new(Limits::paper(), None);
        let t0 = 1_700_000_000_123_456_789;
        assert_eq!(p.push_imu(&imu(t0, 1.0)).len(), 1);
        let out = p.push_imu(&imu(t0 + 1_000_000_001, 2.7));
        let LoadsMsg::Event(ev) = &out[1].msg else {
            panic!("{out:?}")
        };
        assert_eq!(ev.start.to_nanos(), t0 + 1_000_000_001);
        assert_eq!(ev.header.stamp.to_nanos(), t0 + 1_000_000_001);
        assert!(ev.in_progress);
        let out = p.push_imu(&imu(t0 + 1_500_000_003, 1.0));
        let closes: Vec<_> = out
            .iter()
            .filter_map(|o| match &o.msg {
                LoadsMsg::Event(e) => Some(e),
                _ => None,
            })
            .collect();
        assert_eq!(closes.len(), 2);
        assert_eq!(closes[0].end.to_nanos(), t0 + 1_500_000_003);
        assert!((closes[0].duration - 0.500000002).abs() < 1e-12);
        assert_eq!(p.t0_ns(), Some(t0));
    }

    #[test]
    fn unknown_acceleration_and_bad_samples_are_skipped_and_counted() {
        let mut p = LoadsProcessor::new(Limits::paper(), None);
        let mut m = imu(10, 0.0);
        m.linear_acceleration_covariance[0] = -1.0;
        assert!(p.push_imu(&m).is_empty());
        assert_eq!(p.push_imu(&imu(2_000, 1.0)).len(), 1);
        assert!(p.push_imu(&imu(1_000, 1.0)).is_empty(), "earlier stamp");
        let c = p.counters();
        assert_eq!(
            (
                c.imu_messages,
                c.imu_without_acceleration,
                c.samples_rejected
            ),
            (3, 1, 1)
        );
        assert_eq!(p.report().summary().samples, 1);
    }

    #[test]
    fn wrong_type_and_garbage_are_errors_naming_the_topic() {
        let mut p = LoadsProcessor::new(Limits::paper(), None);
        let e = p
            .push_cdr(DEFAULT_IMU_TOPIC, "std_msgs/msg/String", 5, &[0, 1, 0, 0])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/uav/imu/data") && e.contains("sensor_msgs/msg/Imu"),
            "{e}"
        );
        let e = p
            .push_cdr(
                DEFAULT_IMU_TOPIC,
                "sensor_msgs/msg/Imu",
                5,
                &[0, 1, 0, 0, 1],
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("log time 5 ns"), "{e}");
        assert!(p.push_cdr("/other", "x/msg/Y", 5, &[]).unwrap().is_empty());
        let cdr = imu(7, 1.0).to_cdr().unwrap();
        assert_eq!(
            p.push_cdr(DEFAULT_IMU_TOPIC, "sensor_msgs/Imu", 7, &cdr)
                .unwrap()
                .len(),
            1
        );
        assert_eq!(p.counters().decode_errors, 2);
    }

    #[test]
    fn critical_needs_the_lock_status_seen_before_the_first_sample() {
        let mut p = LoadsProcessor::new(Limits::paper(), None);
        p.push_lock_status(&LockStatus {
            header: Header::new(0, "wing"),
            released: true,
            all_locked: false,
            ..Default::default()
        });
        let out = p.push_imu(&imu(1_000, 1.0));
        let kinds: Vec<u8> = out
            .iter()
            .filter_map(|o| match &o.msg {
                LoadsMsg::Event(e) => Some(e.kind),
                _ => None,
            })
            .collect();
        assert_eq!(kinds, vec![OverloadEvent::CRITICAL]);
        let fin = p.finish();
        assert_eq!(fin.len(), 1);
        assert!(fin[0].event.as_ref().is_some_and(|e| e.truncated));
    }
}

//! The one state model both sources feed: every value the dashboard shows, with the local time
//! it arrived, and the derived values (attitude, load factor and its peaks, link health, time
//! since the wing release).
//!
//! Sources turn what they receive into [`Update`]s and hand them to [`Model::apply`] with the
//! local receive time; the screen and the status line read a [`MonitorState`] snapshot. The
//! model does no I/O and takes the time as an argument, so it is tested without sockets.
//!
//! Times: `*_ns` are nanoseconds since the Unix epoch on this machine's clock (receive times);
//! durations are seconds. Units SI, load factors in g (g0 = 9.80665 m/s^2), angles in radians.

use std::collections::VecDeque;

use morphwing_loads::{Limits, LoadMonitor, LoadSample, WingState};
use morphwing_msgs::msg::{
    Airdata, LinkStatus, LoadFactor, LockStatus, OverloadEvent, StatusText, VehicleState,
    WingDeploymentState,
};
use morphwing_msgs::sensor_msgs::msg::{BatteryState, Imu, NavSatFix};

use crate::attitude::{self, Attitude};

/// Standard gravity [m/s^2]: n_z = linear_acceleration.z (FLU) / G0.
pub const G0: f64 = morphwing_loads::G0;

/// Settings of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSettings {
    /// A value older than this is shown as stale [s]. Default 3 s: three missed 1 Hz
    /// `/uav/link` reports, the slowest stream the dashboard relies on (no source gives a
    /// figure; MAVROS has no staleness display at all).
    pub stale_after_s: f64,
    /// The loads node's `/loads/load_factor` is used while its latest message is younger than
    /// this [s]; after that the monitor's own evaluation of the IMU takes over. Default 1 s:
    /// the loads node publishes per IMU sample (25-50 Hz), so 1 s is 25 missed samples.
    pub remote_loads_timeout_s: f64,
    /// Overload events kept for the events panel. Default 50.
    pub max_events: usize,
    /// STATUSTEXT lines kept. Default 50.
    pub max_texts: usize,
    /// The local loads monitor restarts when the IMU time goes back by more than this [s] (a
    /// bag replayed in a loop); smaller steps back drop the sample. Default 1 s.
    pub restart_on_time_jump_s: f64,
}

impl Default for ModelSettings {
    fn default() -> Self {
        ModelSettings {
            stale_after_s: 3.0,
            remote_loads_timeout_s: 1.0,
            max_events: 50,
            max_texts: 50,
            restart_on_time_jump_s: 1.0,
        }
    }
}

/// A value and the local time it arrived.
#[derive(Debug, Clone, PartialEq)]
pub struct Stamped<T> {
    /// The value.
    pub value: T,
    /// Local receive time [ns since the Unix epoch].
    pub rx_ns: i64,
}

impl<T> Stamped<T> {
    /// Age at `now_ns` [s].
    pub fn age(&self, now_ns: i64) -> f64 {
        (now_ns - self.rx_ns) as f64 * 1e-9
    }
}

/// What fed the monitor.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// ROS 2 topics of the bridge, the wing and the loads nodes.
    Ros {
        /// ROS domain id.
        domain: u16,
        /// Resolved topic prefixes (uav, wing, loads).
        namespaces: [String; 3],
    },
    /// MAVLink directly.
    Mavlink {
        /// Link address.
        url: String,
        /// The wing topics also come from ROS 2 (`--with-ros`).
        wing_from_ros: bool,
    },
}

impl Source {
    /// One-line description.
    pub fn label(&self) -> String {
        match self {
            Source::Ros { domain, namespaces } => format!(
                "ROS 2 domain {domain} ({} {} {})",
                namespaces[0], namespaces[1], namespaces[2]
            ),
            Source::Mavlink { url, wing_from_ros } => {
                if *wing_from_ros {
                    format!("MAVLink {url} + ROS 2 wing topics")
                } else {
                    format!("MAVLink {url}")
                }
            }
        }
    }

    /// The short form for the status line (the address, or `ros:DOMAIN`).
    pub fn short(&self) -> String {
        match self {
            Source::Ros { domain, .. } => format!("ros:{domain}"),
            Source::Mavlink { url, .. } => url.clone(),
        }
    }

    /// Whether lock states can arrive at all (ROS wing topics available).
    pub fn has_lock_states(&self) -> bool {
        match self {
            Source::Ros { .. } => true,
            Source::Mavlink { wing_from_ros, .. } => *wing_from_ros,
        }
    }
}

/// How the wing release became known.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Release {
    /// `/wing/release` (std_msgs/Empty) from the bridge.
    Ros,
    /// The vehicle's NAMED_VALUE_INT "WING_REL" with the release instant [ms since boot].
    Vehicle {
        /// The release instant on the vehicle clock [ms since boot].
        release_boot_ms: u32,
    },
}

/// One input to the model.
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::large_enum_variant)]
pub enum Update {
    /// `/uav/state`.
    Vehicle(VehicleState),
    /// `/uav/imu/data` (orientation FLU in ENU, specific force FLU).
    Imu(Imu),
    /// `/uav/airdata`.
    Airdata(Airdata),
    /// `/uav/global_position/global`.
    Global(NavSatFix),
    /// `/uav/global_position/rel_alt` [m].
    RelAlt(f64),
    /// `/uav/battery`.
    Battery(BatteryState),
    /// `/uav/link`.
    Link(LinkStatus),
    /// `/uav/statustext`.
    StatusText(StatusText),
    /// `/wing/deployment_state`.
    Deployment(WingDeploymentState),
    /// `/wing/lock_status`.
    Lock(LockStatus),
    /// The wing was released.
    Release(Release),
    /// The vehicle clock [ms since boot] (MAVLink `time_boot_ms` of a frame just received).
    VehicleClock(u32),
    /// `/loads/load_factor`.
    LoadFactor(LoadFactor),
    /// `/loads/events`.
    Overload(OverloadEvent),
}

/// Where a load-factor evaluation or event comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadOrigin {
    /// The loads node (`/loads/load_factor`, `/loads/events`).
    Node,
    /// The monitor's own [`LoadMonitor`] on the IMU, with `--limits` (or the paper's).
    Local,
}

impl LoadOrigin {
    /// `node` or `local`.
    pub fn name(self) -> &'static str {
        match self {
            LoadOrigin::Node => "node",
            LoadOrigin::Local => "local",
        }
    }
}

/// One load-factor evaluation (the fields of `morphwing_msgs/LoadFactor` the screen shows).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadValue {
    /// Load factor compared with the limits (after the filter) [g].
    pub n_z: f64,
    /// Unfiltered load factor [g].
    pub n_z_raw: f64,
    /// Positive limit [g].
    pub limit_positive: f64,
    /// Negative limit [g].
    pub limit_negative: f64,
    /// Positive ultimate [g].
    pub ultimate_positive: f64,
    /// Negative ultimate [g].
    pub ultimate_negative: f64,
    /// `LoadFactor.status` (OK 0, WARNING 1, LIMIT_EXCEEDED 2, ULTIMATE_EXCEEDED 3).
    pub status: u8,
    /// Smallest margin of safety [1].
    pub margin: f64,
    /// Load-factor margin [1].
    pub margin_load: f64,
    /// Skeleton stress margin [1].
    pub margin_skeleton: f64,
    /// Skin deflection margin [1].
    pub margin_skin: f64,
}

/// One overload episode as the events panel shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct EventView {
    /// Who detected it.
    pub origin: LoadOrigin,
    /// `OverloadEvent.kind`.
    pub kind: u8,
    /// First sample beyond the threshold [ns since the Unix epoch on the samples' clock].
    pub start_ns: i64,
    /// Duration so far / in total [s].
    pub duration_s: f64,
    /// Peak |n_z| with its sign [g].
    pub peak_n_z: f64,
    /// The threshold crossed, with its sign [g].
    pub limit: f64,
    /// Still going on.
    pub in_progress: bool,
    /// Every unit locked during the episode (false also when unknown).
    pub wing_locked: bool,
    /// The human-readable summary.
    pub description: String,
    /// Local receive time of the latest message about it [ns].
    pub rx_ns: i64,
}

/// A peak of the load factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Value [g].
    pub n_z: f64,
    /// Local time it was seen [ns].
    pub rx_ns: i64,
}

/// Load-factor part of the state.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadsView {
    /// Latest `/loads/load_factor`.
    pub node: Option<Stamped<LoadValue>>,
    /// Latest local evaluation.
    pub local: Option<Stamped<LoadValue>>,
    /// Largest positive n_z since start or the last reset (of the origin in use) [g].
    pub peak_positive: Option<Peak>,
    /// Most negative n_z since start or the last reset [g].
    pub peak_negative: Option<Peak>,
    /// Warning fraction of the limits (for the gauge marks; not in LoadFactor) [1].
    pub warning_fraction: f64,
    /// IMU samples the local monitor rejected (non-finite, time backwards).
    pub rejected_samples: u64,
}

/// Wing part of the state.
#[derive(Debug, Clone, PartialEq)]
pub struct WingView {
    /// Latest `/wing/deployment_state`.
    pub deployment: Option<Stamped<WingDeploymentState>>,
    /// Latest `/wing/lock_status`.
    pub lock: Option<Stamped<LockStatus>>,
    /// The first release seen.
    pub release: Option<Stamped<Release>>,
}

/// Everything the dashboard shows. Cloned for each screen refresh.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorState {
    /// What feeds the monitor.
    pub source: Source,
    /// When the monitor started [ns].
    pub started_ns: i64,
    /// Latest `/uav/state`.
    pub vehicle: Option<Stamped<VehicleState>>,
    /// Local time of the latest HEARTBEAT known to have arrived [ns].
    pub heartbeat_rx_ns: Option<i64>,
    /// VehicleState messages received.
    pub vehicle_messages: u64,
    /// Latest `/uav/link`.
    pub link: Option<Stamped<LinkStatus>>,
    /// Attitude from the latest IMU orientation.
    pub attitude: Option<Stamped<Attitude>>,
    /// Body rates of the latest IMU sample, FLU [rad/s].
    pub body_rates_flu: Option<[f64; 3]>,
    /// Load factor of the latest IMU sample with a known acceleration [g].
    pub imu_n_z: Option<Stamped<f64>>,
    /// Latest `/uav/airdata`.
    pub airdata: Option<Stamped<Airdata>>,
    /// Latest `/uav/global_position/global`.
    pub global: Option<Stamped<NavSatFix>>,
    /// Latest `/uav/global_position/rel_alt` [m].
    pub rel_alt: Option<Stamped<f64>>,
    /// Latest `/uav/battery`.
    pub battery: Option<Stamped<BatteryState>>,
    /// Latest STATUSTEXT lines, newest last.
    pub texts: VecDeque<Stamped<StatusText>>,
    /// Wing.
    pub wing: WingView,
    /// Vehicle clock: latest `time_boot_ms` [ms] and when it arrived.
    pub vehicle_clock: Option<Stamped<u32>>,
    /// Load factor.
    pub loads: LoadsView,
    /// Overload episodes, oldest first.
    pub events: Vec<EventView>,
    /// Settings.
    pub settings: ModelSettings,
}

/// Link health summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Connection {
    /// Nothing received yet.
    NoData,
    /// The vehicle's HEARTBEAT arrives.
    Connected,
    /// The vehicle's HEARTBEAT timed out.
    Lost,
    /// ROS: the bridge's `/uav/link` and `/uav/state` have gone silent.
    BridgeSilent,
    /// Frames arrive, but never a HEARTBEAT of the target system (wrong `--target-sysid`?).
    NoHeartbeat,
}

impl Connection {
    /// Upper-case name.
    pub fn name(self) -> &'static str {
        match self {
            Connection::NoData => "NO DATA",
            Connection::Connected => "CONNECTED",
            Connection::Lost => "LOST",
            Connection::BridgeSilent => "BRIDGE SILENT",
            Connection::NoHeartbeat => "NO HEARTBEAT",
        }
    }
}

fn stamp_ns(t: &morphwing_msgs::builtin_interfaces::msg::Time) -> i64 {
    t.to_nanos()
}

impl MonitorState {
    /// An empty state.
    pub fn new(source: Source, started_ns: i64, settings: ModelSettings, limits: &Limits) -> Self {
        MonitorState {
            source,
            started_ns,
            vehicle: None,
            heartbeat_rx_ns: None,
            vehicle_messages: 0,
            link: None,
            attitude: None,
            body_rates_flu: None,
            imu_n_z: None,
            airdata: None,
            global: None,
            rel_alt: None,
            battery: None,
            texts: VecDeque::new(),
            wing: WingView {
                deployment: None,
                lock: None,
                release: None,
            },
            vehicle_clock: None,
            loads: LoadsView {
                node: None,
                local: None,
                peak_positive: None,
                peak_negative: None,
                warning_fraction: limits.load_factor.warning_fraction,
                rejected_samples: 0,
            },
            events: Vec::new(),
            settings,
        }
    }

    /// Whether `rx_ns` is older than the stale age at `now_ns`.
    pub fn is_stale(&self, rx_ns: i64, now_ns: i64) -> bool {
        (now_ns - rx_ns) as f64 * 1e-9 > self.settings.stale_after_s
    }

    /// The load-factor origin in use at `now_ns`: the loads node while it publishes, else local.
    pub fn load_origin(&self, now_ns: i64) -> LoadOrigin {
        match &self.loads.node {
            Some(n) if n.age(now_ns) <= self.settings.remote_loads_timeout_s => LoadOrigin::Node,
            _ => LoadOrigin::Local,
        }
    }

    /// The evaluation in use at `now_ns` and its origin.
    pub fn load(&self, now_ns: i64) -> Option<(&Stamped<LoadValue>, LoadOrigin)> {
        match self.load_origin(now_ns) {
            LoadOrigin::Node => self.loads.node.as_ref().map(|v| (v, LoadOrigin::Node)),
            LoadOrigin::Local => self
                .loads
                .local
                .as_ref()
                .map(|v| (v, LoadOrigin::Local))
                .or_else(|| self.loads.node.as_ref().map(|v| (v, LoadOrigin::Node))),
        }
    }

    /// Events of the origin in use at `now_ns`, oldest first. Local events are shown only while
    /// no loads node is publishing.
    pub fn shown_events(&self, now_ns: i64) -> Vec<&EventView> {
        let origin = if self.loads.node.is_some()
            || self.events.iter().any(|e| e.origin == LoadOrigin::Node)
        {
            // Once a loads node has been heard, its events are authoritative while it is
            // alive; local ones fill in only when it is silent.
            self.load_origin(now_ns)
        } else {
            LoadOrigin::Local
        };
        self.events.iter().filter(|e| e.origin == origin).collect()
    }

    /// Heartbeat age at `now_ns` [s]: the smaller of the bridge's `LinkStatus.heartbeat_age`
    /// aged by the time since it arrived, and the time since the last HEARTBEAT state message;
    /// `None` before either.
    pub fn heartbeat_age(&self, now_ns: i64) -> Option<f64> {
        let from_link = self
            .link
            .as_ref()
            .map(|l| l.value.heartbeat_age + l.age(now_ns))
            .filter(|a| a.is_finite());
        let from_state = self.heartbeat_rx_ns.map(|t| (now_ns - t) as f64 * 1e-9);
        match (from_link, from_state) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Connection summary at `now_ns`.
    pub fn connection(&self, now_ns: i64) -> Connection {
        let state = self.vehicle.as_ref();
        let link = self.link.as_ref();
        if state.is_none() && link.is_none() {
            return Connection::NoData;
        }
        if matches!(self.source, Source::Ros { .. }) {
            let link_silent = link.is_none_or(|l| self.is_stale(l.rx_ns, now_ns));
            let state_silent = state.is_none_or(|s| self.is_stale(s.rx_ns, now_ns));
            if link_silent && state_silent {
                return Connection::BridgeSilent;
            }
        }
        if state.is_none()
            && let Some(l) = link
            && !l.value.connected
        {
            return if l.value.frames_received > 0 {
                Connection::NoHeartbeat
            } else {
                Connection::NoData
            };
        }
        // The latest of the two reports decides.
        let from_state = state.map(|s| (s.rx_ns, s.value.connected));
        let from_link = link.map(|l| (l.rx_ns, l.value.connected));
        let latest = match (from_state, from_link) {
            (Some(a), Some(b)) => {
                if a.0 >= b.0 {
                    a
                } else {
                    b
                }
            }
            (Some(a), None) | (None, Some(a)) => a,
            (None, None) => return Connection::NoData,
        };
        if latest.1 {
            Connection::Connected
        } else {
            Connection::Lost
        }
    }

    /// Time since the wing release at `now_ns` [s]: from the wing node's deployment state when
    /// there is one after the release, else from the vehicle clock (MAVLink) or the receive
    /// time of `/wing/release` (ROS). `None` before a release.
    pub fn time_since_release(&self, now_ns: i64) -> Option<f64> {
        if let Some(d) = &self.wing.deployment
            && d.value.phase != WingDeploymentState::STOWED
        {
            return Some(d.value.time_since_release);
        }
        let r = self.wing.release.as_ref()?;
        match r.value {
            Release::Vehicle { release_boot_ms } => {
                let clock = self.vehicle_clock.as_ref()?;
                Some((clock.value as f64 - release_boot_ms as f64) * 1e-3)
            }
            Release::Ros => Some(r.age(now_ns)),
        }
    }

    /// The wing phase name at `now_ns`: the deployment state's phase, else `RELEASED` after a
    /// release seen on MAVLink or `/wing/release`, else `None`.
    pub fn wing_phase(&self) -> Option<String> {
        if let Some(d) = &self.wing.deployment {
            return Some(crate::names::wing_phase(d.value.phase));
        }
        if self.wing.release.is_some() {
            return Some("RELEASED".into());
        }
        None
    }

    /// Locked units and unit count, from the lock status (or the deployment state's units).
    pub fn locked_units(&self) -> Option<(usize, usize)> {
        if let Some(l) = &self.wing.lock {
            let locked = l
                .value
                .lock_state
                .iter()
                .filter(|&&s| s == morphwing_msgs::msg::UnitState::LOCKED)
                .count();
            let n = (l.value.unit_count as usize).max(l.value.lock_state.len());
            return Some((locked, n));
        }
        if let Some(d) = &self.wing.deployment
            && !d.value.units.is_empty()
        {
            let locked = d
                .value
                .units
                .iter()
                .filter(|u| u.lock_state == morphwing_msgs::msg::UnitState::LOCKED)
                .count();
            return Some((locked, d.value.units.len()));
        }
        None
    }

    /// Per-unit lock states (UnitState constants), root first.
    pub fn unit_locks(&self) -> Option<Vec<u8>> {
        if let Some(l) = &self.wing.lock {
            return Some(l.value.lock_state.clone());
        }
        self.wing
            .deployment
            .as_ref()
            .filter(|d| !d.value.units.is_empty())
            .map(|d| d.value.units.iter().map(|u| u.lock_state).collect())
    }
}

/// The state and the local loads monitor.
#[derive(Debug)]
pub struct Model {
    state: MonitorState,
    limits: Limits,
    local: LoadMonitor,
}

fn at<T>(rx_ns: i64, value: T) -> Stamped<T> {
    Stamped { value, rx_ns }
}

fn value_of_lf(m: &LoadFactor) -> LoadValue {
    LoadValue {
        n_z: m.n_z,
        n_z_raw: m.n_z_raw,
        limit_positive: m.limit_positive,
        limit_negative: m.limit_negative,
        ultimate_positive: m.ultimate_positive,
        ultimate_negative: m.ultimate_negative,
        status: m.status,
        margin: m.margin_of_safety,
        margin_load: m.margin_of_safety_load,
        margin_skeleton: m.margin_of_safety_skeleton,
        margin_skin: m.margin_of_safety_skin,
    }
}

impl Model {
    /// A model for `source` with the limits of the local loads monitor.
    pub fn new(source: Source, started_ns: i64, settings: ModelSettings, limits: Limits) -> Self {
        Model {
            state: MonitorState::new(source, started_ns, settings, &limits),
            local: LoadMonitor::new(limits.clone()),
            limits,
        }
    }

    /// The state.
    pub fn state(&self) -> &MonitorState {
        &self.state
    }

    /// Forgets the load-factor peaks (the `r` key).
    pub fn reset_peaks(&mut self) {
        self.state.loads.peak_positive = None;
        self.state.loads.peak_negative = None;
    }

    fn note_peak(&mut self, n_z: f64, rx_ns: i64) {
        if !n_z.is_finite() {
            return;
        }
        let l = &mut self.state.loads;
        if n_z > 0.0 && l.peak_positive.is_none_or(|p| n_z > p.n_z) {
            l.peak_positive = Some(Peak { n_z, rx_ns });
        }
        if n_z < 0.0 && l.peak_negative.is_none_or(|p| n_z < p.n_z) {
            l.peak_negative = Some(Peak { n_z, rx_ns });
        }
    }

    fn upsert_event(&mut self, ev: EventView) {
        let events = &mut self.state.events;
        match events
            .iter_mut()
            .find(|e| e.origin == ev.origin && e.kind == ev.kind && e.start_ns == ev.start_ns)
        {
            Some(e) => *e = ev,
            None => {
                events.push(ev);
                let max = self.state.settings.max_events.max(1);
                if events.len() > max {
                    let n = events.len() - max;
                    events.drain(..n);
                }
            }
        }
    }

    /// Applies one update received at `now_ns`.
    pub fn apply(&mut self, update: Update, now_ns: i64) {
        match update {
            Update::Vehicle(v) => {
                self.state.vehicle_messages += 1;
                // A state message with connected = true is sent for each HEARTBEAT. In ROS the
                // first one may be the latched copy of an old HEARTBEAT, so it does not count.
                let first_latched = matches!(self.state.source, Source::Ros { .. })
                    && self.state.vehicle_messages == 1;
                if v.connected && !first_latched {
                    self.state.heartbeat_rx_ns = Some(now_ns);
                }
                self.state.vehicle = Some(at(now_ns, v));
            }
            Update::Imu(imu) => self.on_imu(imu, now_ns),
            Update::Airdata(a) => {
                if a.airspeed.is_finite() {
                    self.local
                        .set_airspeed(stamp_ns(&a.header.stamp) as f64 * 1e-9, a.airspeed);
                }
                self.state.airdata = Some(at(now_ns, a));
            }
            Update::Global(g) => self.state.global = Some(at(now_ns, g)),
            Update::RelAlt(h) => self.state.rel_alt = Some(at(now_ns, h)),
            Update::Battery(b) => self.state.battery = Some(at(now_ns, b)),
            Update::Link(l) => self.state.link = Some(at(now_ns, l)),
            Update::StatusText(t) => {
                self.state.texts.push_back(at(now_ns, t));
                while self.state.texts.len() > self.state.settings.max_texts.max(1) {
                    self.state.texts.pop_front();
                }
            }
            Update::Deployment(d) => {
                if d.phase != WingDeploymentState::STOWED && self.state.wing.release.is_none() {
                    self.state.wing.release = Some(at(now_ns, Release::Ros));
                }
                self.state.wing.deployment = Some(at(now_ns, d));
            }
            Update::Lock(l) => {
                self.local.set_wing_state(
                    stamp_ns(&l.header.stamp) as f64 * 1e-9,
                    WingState {
                        released: l.released,
                        all_locked: l.all_locked,
                    },
                );
                self.state.wing.lock = Some(at(now_ns, l));
            }
            Update::Release(r) => {
                // The first release counts; the vehicle repeats its announcement for 5 s.
                let replace = match (&self.state.wing.release, r) {
                    (None, _) => true,
                    // The vehicle's own release instant beats the receive time of /wing/release.
                    (Some(old), Release::Vehicle { .. }) => old.value == Release::Ros,
                    _ => false,
                };
                if replace {
                    self.state.wing.release = Some(at(now_ns, r));
                }
            }
            Update::VehicleClock(ms) => self.state.vehicle_clock = Some(at(now_ns, ms)),
            Update::LoadFactor(m) => {
                let v = value_of_lf(&m);
                self.state.loads.node = Some(at(now_ns, v));
                self.note_peak(v.n_z, now_ns);
            }
            Update::Overload(e) => {
                let ev = EventView {
                    origin: LoadOrigin::Node,
                    kind: e.kind,
                    start_ns: stamp_ns(&e.start),
                    duration_s: e.duration,
                    peak_n_z: e.peak_n_z,
                    limit: e.limit,
                    in_progress: e.in_progress,
                    wing_locked: e.wing_locked,
                    description: e.description,
                    rx_ns: now_ns,
                };
                self.upsert_event(ev);
            }
        }
    }

    fn on_imu(&mut self, imu: Imu, now_ns: i64) {
        let q = &imu.orientation;
        // MAVROS marks an unknown orientation with covariance[0] = -1.
        if imu.orientation_covariance[0] != -1.0
            && let Some(a) = attitude::from_enu_flu_quaternion(q.w, q.x, q.y, q.z)
        {
            self.state.attitude = Some(Stamped {
                value: a,
                rx_ns: now_ns,
            });
        }
        let w = &imu.angular_velocity;
        self.state.body_rates_flu = Some([w.x, w.y, w.z]);
        // MAVROS (and the bridge) publish imu/data before the first raw IMU sample with a zero
        // acceleration and linear_acceleration_covariance[0] = -1: no load factor in it.
        if imu.linear_acceleration_covariance[0] == -1.0 {
            return;
        }
        let n_z_raw = imu.linear_acceleration.z / G0;
        if !n_z_raw.is_finite() {
            self.state.loads.rejected_samples += 1;
            return;
        }
        self.state.imu_n_z = Some(Stamped {
            value: n_z_raw,
            rx_ns: now_ns,
        });
        let t_s = stamp_ns(&imu.header.stamp) as f64 * 1e-9;
        if let Some(prev) = self.local.last_time_s()
            && prev - t_s > self.state.settings.restart_on_time_jump_s
        {
            tracing::info!(
                from_s = prev,
                to_s = t_s,
                "IMU time jumped back: the local loads monitor restarts"
            );
            self.local = LoadMonitor::new(self.limits.clone());
            if let Some(l) = &self.state.wing.lock {
                self.local.set_wing_state(
                    t_s,
                    WingState {
                        released: l.value.released,
                        all_locked: l.value.all_locked,
                    },
                );
            }
        }
        let sample = LoadSample {
            t_s,
            n_z_raw,
            airspeed_mps: None,
        };
        let e = match self.local.push(sample) {
            Ok(e) => e,
            Err(err) => {
                self.state.loads.rejected_samples += 1;
                tracing::debug!(error = %err, "IMU sample not evaluated");
                return;
            }
        };
        let v = LoadValue {
            n_z: e.n_z,
            n_z_raw: e.n_z_raw,
            limit_positive: e.limit_positive,
            limit_negative: e.limit_negative,
            ultimate_positive: e.ultimate_positive,
            ultimate_negative: e.ultimate_negative,
            status: e.status.as_u8(),
            margin: e.margin_of_safety,
            margin_load: e.margin_of_safety_load,
            margin_skeleton: e.margin_of_safety_skeleton,
            margin_skin: e.margin_of_safety_skin,
        };
        self.state.loads.local = Some(Stamped {
            value: v,
            rx_ns: now_ns,
        });
        if self.state.load_origin(now_ns) == LoadOrigin::Local {
            self.note_peak(v.n_z, now_ns);
        }
        for ev in e.events {
            let start_ns = (ev.start_s * 1e9).round() as i64;
            self.upsert_event(EventView {
                origin: LoadOrigin::Local,
                kind: ev.kind.as_u8(),
                start_ns,
                duration_s: ev.duration_s,
                peak_n_z: ev.peak_n_z,
                limit: ev.limit_g,
                in_progress: ev.in_progress,
                wing_locked: ev.wing_locked.unwrap_or(false),
                description: ev.description,
                rx_ns: now_ns,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use morphwing_msgs::builtin_interfaces::msg::Time;
    use morphwing_msgs::std_msgs::msg::Header;

    const T0: i64 = 1_700_000_000_000_000_000;

    fn model(source: Source) -> Model {
        Model::new(source, T0, ModelSettings::default(), Limits::paper())
    }

    fn mav() -> Source {
        Source::Mavlink {
            url: "udpin:0.0.0.0:14550".into(),
            wing_from_ros: false,
        }
    }

    fn ros() -> Source {
        Source::Ros {
            domain: 7,
            namespaces: ["/uav".into(), "/wing".into(), "/loads".into()],
        }
    }

    fn imu(t_ns: i64, a_z: f64) -> Imu {
        Imu {
            header: Header {
                stamp: Time::from_nanos(t_ns),
                frame_id: "base_link".into(),
            },
            orientation: morphwing_msgs::geometry_msgs::msg::Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
            linear_acceleration: morphwing_msgs::geometry_msgs::msg::Vector3 {
                x: 0.0,
                y: 0.0,
                z: a_z,
            },
            ..Default::default()
        }
    }

    #[test]
    fn local_load_factor_status_peaks_and_events() {
        let mut m = model(mav());
        let ms = 1_000_000;
        m.apply(Update::Imu(imu(T0, G0)), T0);
        let (v, o) = m.state().load(T0).expect("evaluated");
        assert_eq!(o, LoadOrigin::Local);
        assert!((v.value.n_z - 1.0).abs() < 1e-12);
        assert_eq!(v.value.status, 0);
        // A pull to 2.8 g: WARNING and LIMIT_EXCEEDED episodes open.
        m.apply(Update::Imu(imu(T0 + 20 * ms, 2.8 * G0)), T0 + 20 * ms);
        let s = m.state();
        assert_eq!(s.load(T0).map(|x| x.0.value.status), Some(2));
        assert_eq!(s.events.len(), 2);
        assert!(
            s.events
                .iter()
                .all(|e| e.in_progress && e.origin == LoadOrigin::Local)
        );
        // Back to 1 g: both close, in place.
        m.apply(Update::Imu(imu(T0 + 60 * ms, G0)), T0 + 60 * ms);
        let s = m.state();
        assert_eq!(s.events.len(), 2);
        let lim = s.events.iter().find(|e| e.kind == 2).expect("limit event");
        assert!(!lim.in_progress);
        assert!((lim.duration_s - 0.04).abs() < 1e-6, "{lim:?}");
        assert!((lim.peak_n_z - 2.8).abs() < 1e-12);
        assert_eq!(lim.limit, 2.5);
        assert!((s.loads.peak_positive.map(|p| p.n_z).unwrap_or(0.0) - 2.8).abs() < 1e-12);
        m.apply(Update::Imu(imu(T0 + 80 * ms, -0.5 * G0)), T0 + 80 * ms);
        assert_eq!(m.state().loads.peak_negative.map(|p| p.n_z), Some(-0.5));
        m.reset_peaks();
        assert_eq!(m.state().loads.peak_positive, None);
        assert_eq!(m.state().loads.peak_negative, None);
    }

    #[test]
    fn unknown_acceleration_is_not_a_load_factor() {
        let mut m = model(mav());
        let mut i = imu(T0, 0.0);
        i.linear_acceleration_covariance[0] = -1.0;
        m.apply(Update::Imu(i), T0);
        assert!(m.state().attitude.is_some());
        assert!(m.state().imu_n_z.is_none());
        assert!(m.state().load(T0).is_none());
        let mut i = imu(T0, f64::NAN);
        i.linear_acceleration_covariance[0] = 0.0;
        m.apply(Update::Imu(i), T0);
        assert_eq!(m.state().loads.rejected_samples, 1);
    }

    #[test]
    fn loads_node_wins_while_it_publishes() {
        let mut m = model(ros());
        m.apply(Update::Imu(imu(T0, 2.0 * G0)), T0);
        let lf = LoadFactor {
            n_z: 1.5,
            n_z_raw: 1.6,
            limit_positive: 3.0,
            limit_negative: -1.2,
            ultimate_positive: 4.5,
            ultimate_negative: -1.8,
            status: 0,
            ..Default::default()
        };
        m.apply(Update::LoadFactor(lf), T0 + 1000);
        let (v, o) = m.state().load(T0 + 2000).expect("value");
        assert_eq!(o, LoadOrigin::Node);
        assert_eq!(v.value.n_z, 1.5);
        assert_eq!(v.value.limit_positive, 3.0);
        // Silent for longer than the timeout: the local evaluation takes over.
        let later = T0 + 2_000_000_000;
        m.apply(Update::Imu(imu(later, 1.1 * G0)), later);
        let (v, o) = m.state().load(later).expect("value");
        assert_eq!(o, LoadOrigin::Local);
        assert!((v.value.n_z - 1.1).abs() < 1e-12);
        // The node's events replace local ones in the panel while it publishes.
        let ev = OverloadEvent {
            kind: 1,
            start: Time::from_nanos(later),
            end: Time::from_nanos(later),
            peak_n_z: 2.3,
            limit: 2.25,
            in_progress: true,
            ..Default::default()
        };
        m.apply(Update::Overload(ev.clone()), later);
        m.apply(Update::LoadFactor(LoadFactor::default()), later);
        let shown = m.state().shown_events(later);
        assert_eq!(shown.len(), 1);
        assert_eq!(shown[0].origin, LoadOrigin::Node);
        // Its closing message updates the same entry.
        let mut closing = ev;
        closing.in_progress = false;
        closing.duration = 0.3;
        m.apply(Update::Overload(closing), later + 1);
        let shown = m.state().shown_events(later + 1);
        assert_eq!(shown.len(), 1);
        assert!(!shown[0].in_progress);
        assert_eq!(shown[0].duration_s, 0.3);
    }

    #[test]
    fn heartbeat_age_and_connection() {
        let mut m = model(mav());
        assert_eq!(m.state().connection(T0), Connection::NoData);
        let vs = VehicleState {
            connected: true,
            mode: "AUTO".into(),
            ..Default::default()
        };
        m.apply(Update::Vehicle(vs.clone()), T0);
        assert_eq!(m.state().connection(T0), Connection::Connected);
        assert_eq!(m.state().heartbeat_age(T0 + 400_000_000), Some(0.4));
        let mut lost = vs.clone();
        lost.connected = false;
        m.apply(Update::Vehicle(lost), T0 + 10_000_000_000);
        assert_eq!(m.state().connection(T0 + 10_000_000_000), Connection::Lost);

        // Frames but no HEARTBEAT of the target.
        let mut n = model(mav());
        let frames_only = LinkStatus {
            connected: false,
            frames_received: 10,
            heartbeat_age: f64::INFINITY,
            ..Default::default()
        };
        n.apply(Update::Link(frames_only), T0);
        assert_eq!(n.state().connection(T0), Connection::NoHeartbeat);
        assert_eq!(n.state().heartbeat_age(T0), None);

        // ROS: the first (latched) state is no heartbeat; the link's age is extrapolated.
        let mut r = model(ros());
        r.apply(Update::Vehicle(vs.clone()), T0);
        assert_eq!(r.state().heartbeat_age(T0), None);
        let link = LinkStatus {
            connected: true,
            heartbeat_age: 0.5,
            ..Default::default()
        };
        r.apply(Update::Link(link), T0);
        let a = r.state().heartbeat_age(T0 + 300_000_000).expect("age");
        assert!((a - 0.8).abs() < 1e-9, "{a}");
        assert_eq!(r.state().connection(T0 + 1), Connection::Connected);
        assert_eq!(
            r.state().connection(T0 + 4_000_000_000),
            Connection::BridgeSilent
        );
    }

    #[test]
    fn wing_release_from_the_vehicle_clock() {
        let mut m = model(mav());
        assert_eq!(m.state().wing_phase(), None);
        m.apply(Update::VehicleClock(10_000), T0);
        m.apply(
            Update::Release(Release::Vehicle {
                release_boot_ms: 9_000,
            }),
            T0,
        );
        m.apply(Update::VehicleClock(12_500), T0 + 10);
        assert_eq!(m.state().wing_phase().as_deref(), Some("RELEASED"));
        assert_eq!(m.state().time_since_release(T0 + 10), Some(3.5));
        // Repeated announcements of the same release change nothing.
        m.apply(
            Update::Release(Release::Vehicle {
                release_boot_ms: 9_000,
            }),
            T0 + 20,
        );
        assert_eq!(m.state().time_since_release(T0 + 20), Some(3.5));
        assert_eq!(m.state().locked_units(), None);
        assert!(!m.state().source.has_lock_states());
    }

    #[test]
    fn lock_status_feeds_the_critical_check() {
        let mut m = model(ros());
        let lock = LockStatus {
            unit_count: 5,
            locked_count: 3,
            released: true,
            all_locked: false,
            lock_state: vec![1, 1, 1, 0, 0],
            ..Default::default()
        };
        m.apply(Update::Lock(lock), T0);
        assert_eq!(m.state().locked_units(), Some((3, 5)));
        m.apply(Update::Imu(imu(T0, 1.0 * G0)), T0);
        let ev: Vec<_> = m.state().events.iter().map(|e| e.kind).collect();
        assert_eq!(
            ev,
            vec![4],
            "CRITICAL: load carried while units are unlocked"
        );
    }

    #[test]
    fn time_jump_back_restarts_the_local_monitor() {
        let mut m = model(mav());
        m.apply(Update::Imu(imu(T0 + 10_000_000_000, G0)), T0);
        m.apply(Update::Imu(imu(T0 + 9_990_000_000, G0)), T0);
        assert_eq!(
            m.state().loads.rejected_samples,
            1,
            "small step back: dropped"
        );
        m.apply(Update::Imu(imu(T0, 2.0 * G0)), T0);
        assert_eq!(m.state().loads.rejected_samples, 1, "large jump: restarted");
        let v = m.state().loads.local.as_ref().map(|v| v.value.n_z);
        assert_eq!(v, Some(2.0));
    }
}

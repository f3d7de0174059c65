//! `morphwing monitor`: the live terminal dashboard of a flight test.
//!
//! Two sources feed one state model ([`model::Model`]):
//! - ROS 2 (default): the bridge's `/uav/*` topics, the wing node's `/wing/*` and the loads
//!   node's `/loads/*` ([`ros_source`]); prefixes from `--uav-ns`, `--wing-ns`, `--loads-ns`,
//!   names remappable with `--ros-args -r`;
//! - `--url ADDRESS`: the vehicle's MAVLink directly, no ROS graph needed
//!   ([`mavlink_source`]: `morphwing_mavlink`'s transport and `LinkProcessor`, the same MAVROS
//!   conversion as the bridge, our GCS HEARTBEAT and stream-rate requests); the load factor, its
//!   status and the overload events from `morphwing_loads::LoadMonitor` on the converted IMU;
//!   with `--with-ros` the wing's lock states from ROS 2 too.
//!
//! On a terminal it draws the dashboard ([`ui`], [`tui`]: ratatui, ~10 Hz, keys q and r);
//! without one (stdout not a tty) or with `--plain` it prints one `key=value` status line per
//! second ([`plain`]).
//!
//! Units SI (m, s, m/s, rad internally; degrees on screen), frames REP-103 (attitude converted
//! from the ENU/FLU quaternion to the aircraft convention, [`attitude`]).

#![warn(missing_docs)]
// Units are written in brackets, "[m]", "[rad/s]": not intra-doc links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod attitude;
pub mod mavlink_source;
pub mod model;
pub mod names;
pub mod plain;
pub mod ros_source;
pub mod tui;
pub mod ui;

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use morphwing_loads::Limits;
use morphwing_mavlink::transport::Address;
use morphwing_ros::shutdown::Shutdown;

use crate::model::{Model, ModelSettings, Source};

/// Errors of the monitor.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// `--url` is not a link address.
    #[error("--url: {0}")]
    Address(#[from] morphwing_mavlink::transport::AddressError),
    /// The link could not be opened (a server address could not be bound).
    #[error("--url: {0}")]
    Transport(morphwing_mavlink::transport::TransportError),
    /// The link task ended.
    #[error("the MAVLink link {0} closed")]
    LinkClosed(String),
    /// ROS 2 set-up (arguments, names, DDS).
    #[error("ROS 2: {0}")]
    Ros(morphwing_ros::RosError),
    /// The `--limits` file is unreadable or invalid (the error names file, line and field).
    #[error("--limits: {0}")]
    Limits(#[from] morphwing_loads::Error),
    /// The signing key file is unusable.
    #[error("--signing-key: {0}")]
    Key(#[from] morphwing_mavlink::signing::KeyError),
    /// A command-line value is wrong.
    #[error("{0}")]
    Argument(String),
    /// The terminal could not be driven.
    #[error("terminal: {0}")]
    Terminal(std::io::Error),
    /// The log file for the screen mode could not be opened.
    #[error("log file {0}: {1}")]
    LogFile(String, std::io::Error),
    /// Signal handlers could not be installed.
    #[error("signal handling: {0}")]
    Signals(std::io::Error),
}

/// Options of `morphwing monitor`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    about = "Live terminal dashboard of a flight test: link health, attitude, air data, load \
             factor against the limits, wing phase and lock states, overload events",
    after_help = "Keys: q (or Esc, Ctrl-C) quits, r resets the load-factor peaks. Without a \
                  terminal (or with --plain) one key=value status line per second."
)]
pub struct MonitorArgs {
    /// Talk MAVLink to the vehicle directly (no ROS graph needed), rust-mavlink spelling:
    /// udpin:HOST:PORT, udpout:HOST:PORT, tcpin:HOST:PORT, tcpout:HOST:PORT, serial:PORT:BAUD.
    /// Without it, the monitor reads the bridge's ROS 2 topics.
    #[arg(long, value_name = "ADDRESS")]
    pub url: Option<String>,
    /// With --url: also read the wing topics (deployment state, lock status) from ROS 2, for
    /// the lock states MAVLink does not carry.
    #[arg(long, requires = "url")]
    pub with_ros: bool,
    /// Namespace of the bridge's topics (state, imu/data, airdata, link, ...).
    #[arg(long, value_name = "NS", default_value = "/uav")]
    pub uav_ns: String,
    /// Namespace of the wing topics (deployment_state, lock_status, release).
    #[arg(long, value_name = "NS", default_value = "/wing")]
    pub wing_ns: String,
    /// Namespace of the loads topics (load_factor, events).
    #[arg(long, value_name = "NS", default_value = "/loads")]
    pub loads_ns: String,
    /// Structural limits YAML for the monitor's own load-factor evaluation (--url, or ROS
    /// without a loads node) and the gauge's warning marks; default: the paper's
    /// (morphwing_loads config/limits.yaml).
    #[arg(long, value_name = "FILE")]
    pub limits: Option<PathBuf>,
    /// One status line per second instead of the screen, even on a terminal.
    #[arg(long)]
    pub plain: bool,
    /// Exit after this many seconds (default: run until quit or SIGINT/SIGTERM).
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Screen refresh rate [Hz].
    #[arg(long, value_name = "HZ", default_value_t = 10.0)]
    pub refresh_hz: f64,
    /// A value older than this is marked stale [s] (default 3: three missed 1 Hz link reports).
    #[arg(long, value_name = "S", default_value_t = 3.0)]
    pub stale_after: f64,
    /// With --url: our MAVLink system id (255: a ground station).
    #[arg(long, default_value_t = mavlink_source::GCS_SYSID)]
    pub sysid: u8,
    /// With --url: our MAVLink component id (190: MAV_COMP_ID_MISSIONPLANNER).
    #[arg(long, default_value_t = mavlink_source::GCS_COMPID)]
    pub compid: u8,
    /// With --url: the vehicle's system id.
    #[arg(long, default_value_t = 1)]
    pub target_sysid: u8,
    /// With --url: the vehicle's autopilot component id (0: any component of the system).
    #[arg(long, default_value_t = 1)]
    pub target_compid: u8,
    /// With --url: stream rate to ask for, MESSAGE=HZ (name or id; 0 turns it off),
    /// repeatable; added to the bridge's defaults (ATTITUDE, SCALED_IMU, HIGHRES_IMU 50 Hz,
    /// GLOBAL_POSITION_INT, VFR_HUD 10 Hz, GPS_RAW_INT, SYS_STATUS 2 Hz, SYSTEM_TIME 1 Hz).
    #[arg(long = "rate", value_name = "MESSAGE=HZ")]
    pub rates: Vec<String>,
    /// With --url: do not ask the vehicle for streams (it sends what it sends).
    #[arg(long)]
    pub no_stream_requests: bool,
    /// With --url: MAVLink 2 signing key file (64 hex digits, 32 raw bytes or a MAVProxy
    /// passphrase); our frames are signed, unsigned or badly signed input is rejected.
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// Log file while the screen is up (default: ~/.ros/log/morphwing_monitor_<pid>.log, or
    /// $ROS_LOG_DIR).
    #[arg(long, value_name = "FILE")]
    pub log_file: Option<PathBuf>,
}

fn check_args(a: &MonitorArgs) -> Result<(), MonitorError> {
    let bad = |m: String| Err(MonitorError::Argument(m));
    if let Some(d) = a.duration
        && !(d.is_finite() && d > 0.0)
    {
        return bad(format!(
            "--duration {d}: must be a positive number of seconds"
        ));
    }
    if !(a.refresh_hz.is_finite() && a.refresh_hz > 0.0 && a.refresh_hz <= 60.0) {
        return bad(format!(
            "--refresh-hz {}: must be in (0, 60] Hz",
            a.refresh_hz
        ));
    }
    if !(a.stale_after.is_finite() && a.stale_after > 0.0) {
        return bad(format!(
            "--stale-after {}: must be a positive number of seconds",
            a.stale_after
        ));
    }
    if a.url.is_none() {
        for (set, name) in [
            (!a.rates.is_empty(), "--rate"),
            (a.no_stream_requests, "--no-stream-requests"),
            (a.signing_key.is_some(), "--signing-key"),
        ] {
            if set {
                return bad(format!("{name} applies to --url only"));
            }
        }
    }
    Ok(())
}

fn lock(model: &Mutex<Model>) -> std::sync::MutexGuard<'_, Model> {
    match model.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

async fn run_plain(model: Arc<Mutex<Model>>, shutdown: Shutdown) -> Result<(), MonitorError> {
    let start = tokio::time::Instant::now() + Duration::from_secs(1);
    let mut tick = tokio::time::interval_at(start, Duration::from_secs(1));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = shutdown.wait() => return Ok(()),
            _ = tick.tick() => {
                let now = morphwing_ros::clock::system_now_ns();
                let line = plain::status_line(lock(&model).state(), now);
                let mut out = std::io::stdout().lock();
                if writeln!(out, "{line}").and_then(|_| out.flush()).is_err() {
                    // The reader went away (a closed pipe): nothing left to show.
                    shutdown.trigger();
                    return Ok(());
                }
            }
        }
    }
}

/// Runs the monitor until quit, `--duration`, SIGINT or SIGTERM.
pub async fn run_monitor(
    args: MonitorArgs,
    ros: morphwing_ros::RosArgs,
) -> Result<(), MonitorError> {
    check_args(&args)?;
    let (limits, limits_label) = match &args.limits {
        Some(p) => (Limits::from_yaml_file(p)?, p.display().to_string()),
        None => (Limits::paper(), "paper".to_string()),
    };
    let settings = ModelSettings {
        stale_after_s: args.stale_after,
        ..ModelSettings::default()
    };
    let shutdown = Shutdown::on_signals().map_err(MonitorError::Signals)?;
    let started = morphwing_ros::clock::system_now_ns();
    let ns = ros_source::Namespaces {
        uav: args.uav_ns.clone(),
        wing: args.wing_ns.clone(),
        loads: args.loads_ns.clone(),
    };

    let mut _node = None;
    let mut link_task = None;
    let model;
    match &args.url {
        Some(url) => {
            let address: Address = url.parse()?;
            let mut opts = mavlink_source::MavlinkOptions::new(address);
            opts.sysid = args.sysid;
            opts.compid = args.compid;
            opts.target_sysid = args.target_sysid;
            opts.target_compid = args.target_compid;
            opts.request_streams = !args.no_stream_requests;
            let overrides = args
                .rates
                .iter()
                .map(|r| mavlink_source::parse_rate(r))
                .collect::<Result<Vec<_>, _>>()
                .map_err(MonitorError::Argument)?;
            opts.stream_rates = mavlink_source::with_overrides(opts.stream_rates, &overrides);
            if let Some(k) = &args.signing_key {
                opts.signing_key = Some(morphwing_mavlink::SigningKey::from_file(k)?);
            }
            let source = Source::Mavlink {
                url: opts.url.to_string(),
                wing_from_ros: args.with_ros,
            };
            model = Arc::new(Mutex::new(Model::new(source, started, settings, limits)));
            let link = mavlink_source::open(opts).await?;
            if args.with_ros {
                _node = Some(ros_source::start(&ns, true, &ros, &model)?);
            }
            let (m, s) = (Arc::clone(&model), shutdown.clone());
            link_task = Some(tokio::spawn(async move {
                let r = link.run(m, s.clone()).await;
                if r.is_err() {
                    s.trigger();
                }
                r
            }));
        }
        None => {
            let domain = morphwing_ros::node::domain_id_from_env().map_err(MonitorError::Ros)?;
            let source = Source::Ros {
                domain,
                namespaces: [ns.uav.clone(), ns.wing.clone(), ns.loads.clone()],
            };
            model = Arc::new(Mutex::new(Model::new(source, started, settings, limits)));
            _node = Some(ros_source::start(&ns, false, &ros, &model)?);
        }
    }

    if let Some(d) = args.duration {
        let s = shutdown.clone();
        tokio::spawn(async move {
            tokio::time::sleep(Duration::from_secs_f64(d)).await;
            s.trigger();
        });
    }

    let screen = !args.plain && std::io::stdout().is_terminal();
    let ui_result = if screen {
        let log_path = args.log_file.clone().unwrap_or_else(tui::default_log_path);
        let redirect = tui::StderrRedirect::to_file(&log_path)?;
        let info = ui::ScreenInfo {
            log_path: Some(log_path.display().to_string()),
            limits_label,
            refresh_hz: args.refresh_hz,
        };
        let (m, s) = (Arc::clone(&model), shutdown.clone());
        let r = tokio::task::spawn_blocking(move || tui::run(m, s, info))
            .await
            .unwrap_or_else(|e| {
                Err(MonitorError::Terminal(std::io::Error::other(format!(
                    "screen thread: {e}"
                ))))
            });
        drop(redirect);
        r
    } else {
        tracing::info!(source = %lock(&model).state().source.label(), "monitor started (plain)");
        run_plain(Arc::clone(&model), shutdown.clone()).await
    };
    shutdown.trigger();
    if let Some(t) = link_task
        && let Ok(Err(e)) = t.await
    {
        return Err(e);
    }
    ui_result
}

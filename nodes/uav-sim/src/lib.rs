//! The simulated flight-test UAV: a MAVLink 2 vehicle (`morphwing node uav-sim`) flying the
//! paper's flight test (section 5) with the paper's aircraft (Table 1) on the flight model of
//! `morphwing_flight`.
//!
//! It speaks ArduPlane-style MAVLink 2 (system 1, component 1, MAV_TYPE_FIXED_WING,
//! MAV_AUTOPILOT_ARDUPILOTMEGA) over UDP, TCP or a serial port, streams HEARTBEAT, SYS_STATUS,
//! SYSTEM_TIME, GPS_RAW_INT, SCALED_IMU (milli-g), SCALED_PRESSURE, ATTITUDE,
//! ATTITUDE_QUATERNION, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, VFR_HUD, HIGHRES_IMU and
//! BATTERY_STATUS at the rates of [`streams::CATALOGUE`], honours SET_MESSAGE_INTERVAL
//! (COMMAND_LONG and COMMAND_INT), GET_MESSAGE_INTERVAL, REQUEST_MESSAGE and
//! REQUEST_DATA_STREAM, answers every COMMAND_LONG/COMMAND_INT with COMMAND_ACK, and implements
//! the wing protocol agreed with the bridge:
//!
//! - release command: COMMAND_LONG MAV_CMD_DO_GRIPPER (211), param1 = 1 (gripper 1, the
//!   dragrope), param2 = 0 (GRIPPER_ACTION_RELEASE); COMMAND_ACK ACCEPTED when the wing is
//!   stowed (and it is released), DENIED when it already is;
//! - release event (commanded or the profile's own): NAMED_VALUE_INT "WING_REL" = 1 with
//!   time_boot_ms = the release instant, at the release and again every second for 5 s, and
//!   STATUSTEXT NOTICE "Wing released".
//!
//! The simulation runs on its own fixed step (deterministic for a seed); the wall clock only
//! paces the sending (`--speedup`). `--batch-tlog FILE` flies the whole profile without
//! sockets and writes the telemetry as a MAVProxy-style .tlog.
//!
//! MAVLink framing, signing, the transports and the tlog writer are `morphwing_mavlink`'s, the
//! same code the bridge runs: incoming bytes go through its `LinkProcessor` (junk, checksum
//! errors, truncated frames counted as the bridge counts them), outgoing frames through its
//! encoder and `Signer` (`--signing-key`, the bridge's key file format). [`link`] adds the
//! fan-out forms the shared transport lacks (udpin answering every peer, udpbcast, tcpin with
//! several clients).

pub mod link;
pub mod streams;
pub mod vehicle;

use crate::link::{Inbound, LinkAddress, LinkError, LinkOptions, VehicleLink};
use crate::vehicle::{Vehicle, VehicleConfig};
use morphwing_flight::{Profile, ProfileError};
use morphwing_mavlink::signing::KeyError;
use morphwing_mavlink::tlog::TlogWriter;
use morphwing_mavlink::{RawFrame, SigningKey};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// When the flight test starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StartMode {
    /// When the first message from a ground station arrives (the vehicle sits on the runway,
    /// disarmed and streaming, until then).
    OnGcs,
    /// At once.
    Immediately,
}

/// Command-line arguments of `morphwing node uav-sim`.
#[derive(Debug, Clone, clap::Args)]
#[command(
    about = "The simulated morphing-wing UAV: a MAVLink 2 vehicle flying the paper's flight test"
)]
pub struct Args {
    /// Link address, rust-mavlink spelling: udpin:HOST:PORT, udpout:HOST:PORT,
    /// udpbcast:HOST:PORT, tcpin:HOST:PORT, tcpout:HOST:PORT, serial:PORT:BAUD.
    #[arg(long, value_name = "ADDRESS", required_unless_present = "batch_tlog")]
    pub url: Option<String>,
    /// Flight profile: a YAML file, or a shipped one: default, exceedance, gusts, commanded (the
    /// release waits for MAV_CMD_DO_GRIPPER), short (no route, about 78 s).
    #[arg(long, value_name = "FILE", default_value = "default")]
    pub profile: String,
    /// Seed of the sensor noise (the flight is deterministic for a seed).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// MAVLink system id (ArduPilot SYSID_THISMAV).
    #[arg(long, default_value_t = 1)]
    pub sysid: u8,
    /// MAVLink component id (1: MAV_COMP_ID_AUTOPILOT1).
    #[arg(long, default_value_t = 1)]
    pub compid: u8,
    /// Simulation seconds per wall-clock second (1 = real time).
    #[arg(long, value_name = "F", default_value_t = 1.0)]
    pub speedup: f64,
    /// When the flight test starts.
    #[arg(long, value_enum, default_value_t = StartMode::OnGcs)]
    pub start: StartMode,
    /// Exit with status 0 once the flight is complete (landed, stopped, disarmed) and `--linger`
    /// seconds have passed.
    #[arg(long)]
    pub exit_after_landing: bool,
    /// Simulation seconds to keep streaming after the flight completes before an
    /// `--exit-after-landing` exit (so that peers see the disarm and the last events).
    #[arg(long, value_name = "S", default_value_t = 3.0)]
    pub linger: f64,
    /// Stream rate override MESSAGE=HZ (name or id; 0 turns it off), repeatable, e.g.
    /// --rate HIGHRES_IMU=20 --rate RAW_IMU=10.
    #[arg(long = "rate", value_name = "MESSAGE=HZ")]
    pub rates: Vec<String>,
    /// No sockets: fly the whole profile as fast as possible and write the telemetry to this
    /// .tlog file (8-byte big-endian Unix time in us, then the MAVLink 2 frame).
    #[arg(long, value_name = "FILE")]
    pub batch_tlog: Option<PathBuf>,
    /// MAVLink 2 signing key file, as the bridge's: 64 hex digits, 32 raw bytes, or a MAVProxy
    /// passphrase (one line). Every frame sent is signed; unsigned or wrongly signed frames
    /// received are rejected (counted, not answered).
    #[arg(long, value_name = "FILE")]
    pub signing_key: Option<PathBuf>,
    /// Signing link id of the vehicle's frames.
    #[arg(long, value_name = "ID", default_value_t = 0)]
    pub signing_link_id: u8,
    /// Seconds between attempts to reach a tcpout server or to reopen a serial port.
    #[arg(long, value_name = "S", default_value_t = link::DEFAULT_RECONNECT_INTERVAL)]
    pub reconnect_interval: f64,
    /// Outgoing frames queued for a peer (each tcpin client) before frames are dropped; a slow
    /// peer loses frames, it never slows the simulation.
    #[arg(long, value_name = "FRAMES", default_value_t = link::DEFAULT_SEND_QUEUE)]
    pub send_queue: usize,
}

/// Errors of the simulated UAV.
#[derive(Debug, thiserror::Error)]
pub enum UavSimError {
    /// The profile is invalid.
    #[error(transparent)]
    Profile(#[from] ProfileError),
    /// The link could not be set up.
    #[error(transparent)]
    Link(#[from] LinkError),
    /// A command-line value is wrong.
    #[error("{0}")]
    Argument(String),
    /// The batch output could not be written.
    #[error("{path}: {source}")]
    Output {
        /// The file.
        path: String,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// Signal handlers could not be installed.
    #[error("cannot install the signal handlers: {0}")]
    Signals(std::io::Error),
    /// The signing key file is unreadable or malformed.
    #[error("--signing-key: {0}")]
    SigningKey(#[from] KeyError),
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Whether the flight completed (landed, stopped, disarmed).
    pub flight_complete: bool,
    /// Whether a signal ended the run.
    pub interrupted: bool,
    /// Simulation time reached, s.
    pub sim_time_s: f64,
    /// Frames sent (per peer).
    pub frames_sent: u64,
    /// Frames received and accepted (checksum verified; signed, when signing is on).
    pub frames_received: u64,
    /// Frames not sent: a peer's full queue or socket buffer, no peer, or the connection down.
    pub frames_dropped: u64,
    /// Received frames with a checksum mismatch.
    pub crc_errors: u64,
    /// Received junk runs, truncated frames and impossible payload lengths.
    pub parse_errors: u64,
    /// Received frames rejected by signing.
    pub signature_errors: u64,
}

fn vehicle_config(
    args: &Args,
    boot_unix_us: u64,
    start_on_gcs: bool,
    signing_key: Option<SigningKey>,
) -> Result<VehicleConfig, UavSimError> {
    let mut rate_overrides = BTreeMap::new();
    for spec in &args.rates {
        let (id, hz) =
            Vehicle::parse_rate(spec).map_err(|e| UavSimError::Argument(format!("--rate {e}")))?;
        rate_overrides.insert(id, hz);
    }
    Ok(VehicleConfig {
        sysid: args.sysid,
        compid: args.compid,
        rate_overrides,
        start_on_gcs,
        boot_unix_us,
        seed: args.seed,
        signing_key,
        signing_link_id: args.signing_link_id,
    })
}

fn unix_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}

fn unix_now_us() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
}

async fn shutdown_signal() -> Result<(), UavSimError> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut term = signal(SignalKind::terminate()).map_err(UavSimError::Signals)?;
        let mut int = signal(SignalKind::interrupt()).map_err(UavSimError::Signals)?;
        tokio::select! {
            _ = term.recv() => tracing::info!("SIGTERM: stopping"),
            _ = int.recv() => tracing::info!("SIGINT: stopping"),
        }
        Ok(())
    }
    #[cfg(not(unix))]
    {
        tokio::signal::ctrl_c()
            .await
            .map_err(UavSimError::Signals)?;
        Ok(())
    }
}

/// Runs the vehicle until the flight completes (with `--exit-after-landing`) or a signal.
pub async fn run(args: Args) -> Result<RunSummary, UavSimError> {
    if !(args.speedup.is_finite() && args.speedup > 0.0) {
        return Err(UavSimError::Argument(format!(
            "--speedup must be > 0, got {}",
            args.speedup
        )));
    }
    if !(args.linger.is_finite() && args.linger >= 0.0) {
        return Err(UavSimError::Argument(format!(
            "--linger must be >= 0, got {}",
            args.linger
        )));
    }
    if !(args.reconnect_interval.is_finite() && args.reconnect_interval > 0.0) {
        return Err(UavSimError::Argument(format!(
            "--reconnect-interval must be > 0 s, got {}",
            args.reconnect_interval
        )));
    }
    if args.send_queue == 0 {
        return Err(UavSimError::Argument("--send-queue must be >= 1".into()));
    }
    let profile = Profile::named(&args.profile)?;
    let key = match &args.signing_key {
        Some(path) => Some(SigningKey::from_file(path)?),
        None => None,
    };
    if let Some(path) = &args.batch_tlog {
        let cfg = vehicle_config(&args, VehicleConfig::default().boot_unix_us, false, key)?;
        return write_tlog(profile, cfg, path, args.linger);
    }
    let url = args
        .url
        .clone()
        .ok_or_else(|| UavSimError::Argument("--url is required (or --batch-tlog)".into()))?;
    let addr = LinkAddress::parse(&url)?;
    let opts = LinkOptions::new(args.send_queue, args.reconnect_interval);
    let mut link = VehicleLink::open(&addr, &opts).await?;
    let mut events = link
        .take_events()
        .ok_or_else(|| UavSimError::Argument("the link has no event channel".into()))?;
    let mut inbound = Inbound::new(&url, key.clone());
    let signing = key.is_some();
    let cfg = vehicle_config(&args, unix_now_us(), args.start == StartMode::OnGcs, key)?;
    let mut vehicle = Vehicle::new(profile.clone(), cfg);
    tracing::info!(
        url = %url,
        profile = %profile.name,
        seed = args.seed,
        speedup = args.speedup,
        start = ?args.start,
        signing,
        "uav-sim: vehicle {}/{} up",
        args.sysid,
        args.compid
    );
    if args.start == StartMode::OnGcs {
        tracing::info!(
            "waiting for a ground station before the flight test starts (--start immediately to skip)"
        );
    }
    let shutdown = shutdown_signal();
    tokio::pin!(shutdown);
    let wall0 = Instant::now();
    let mut ticker = tokio::time::interval(Duration::from_millis(4));
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut finished_at_us: Option<u64> = None;
    let mut interrupted = false;
    let mut last_step: Option<(usize, &'static str)> = None;
    let mut accepted: Vec<RawFrame> = Vec::new();
    // At most 10 s of simulation per wall tick, so that a huge --speedup cannot starve the I/O.
    let max_steps = (10_000_000 / vehicle.dt_us()).max(1);
    loop {
        tokio::select! {
            r = &mut shutdown => {
                r?;
                interrupted = true;
                break;
            }
            Some(input) = events.recv() => {
                inbound.on_input(input, &mut accepted);
                for frame in accepted.drain(..) {
                    for out in vehicle.handle(&frame) {
                        if let Some(f) = vehicle.encode(&out) {
                            link.send(f.bytes());
                        }
                    }
                }
            }
            _ = ticker.tick() => {
                if signing {
                    vehicle.advance_signing_clock(unix_now_ns());
                }
                let target_us = (wall0.elapsed().as_secs_f64() * args.speedup * 1e6) as u64;
                let mut n = 0;
                while vehicle.time_us() <= target_us && n < max_steps {
                    for out in vehicle.tick() {
                        if let Some(f) = vehicle.encode(&out) {
                            link.send(f.bytes());
                        }
                    }
                    n += 1;
                }
                if let Some(s) = vehicle.last_sample() {
                    let step = (s.step_index, s.step_kind);
                    if last_step != Some(step) {
                        tracing::info!(t_s = format!("{:.2}", s.t_s), "step {}: {}", s.step_index, s.step_kind);
                        last_step = Some(step);
                    }
                }
                if vehicle.finished() {
                    let now = vehicle.time_us();
                    let t_done = *finished_at_us.get_or_insert_with(|| {
                        tracing::info!("flight test complete");
                        now
                    });
                    if args.exit_after_landing && now.saturating_sub(t_done) as f64 >= args.linger * 1e6 {
                        break;
                    }
                }
            }
        }
    }
    let sent = link.counts();
    let got = inbound.counts();
    let summary = RunSummary {
        flight_complete: vehicle.finished(),
        interrupted,
        sim_time_s: vehicle.time_us() as f64 / 1e6,
        frames_sent: sent.sent,
        frames_received: got.frames,
        frames_dropped: sent.dropped,
        crc_errors: got.crc_errors,
        parse_errors: got.parse_errors,
        signature_errors: got.signature_errors,
    };
    tracing::info!(
        sent = summary.frames_sent,
        dropped = summary.frames_dropped,
        received = summary.frames_received,
        bytes_received = got.bytes,
        crc_errors = got.crc_errors,
        parse_errors = got.parse_errors,
        unknown_msgids = got.unknown_msgids,
        signature_errors = got.signature_errors,
        sim_time_s = summary.sim_time_s,
        "uav-sim stopped"
    );
    Ok(summary)
}

/// Flies `profile` to the end without sockets (starting at once) and writes every frame the
/// vehicle sends to `path` as a .tlog (8-byte big-endian Unix time in us = boot time of `cfg`
/// plus simulation time, then the frame). Keeps streaming `linger` s after the flight completes.
pub fn write_tlog(
    profile: Profile,
    cfg: VehicleConfig,
    path: &std::path::Path,
    linger: f64,
) -> Result<RunSummary, UavSimError> {
    let out_err = |source| UavSimError::Output {
        path: path.display().to_string(),
        source,
    };
    let mut w = TlogWriter::create(path).map_err(out_err)?;
    let boot = cfg.boot_unix_us;
    let mut vehicle = Vehicle::new(
        profile.clone(),
        VehicleConfig {
            start_on_gcs: false,
            ..cfg
        },
    );
    let max_us = ((profile.simulation.max_flight_time_s + linger + 10.0) * 1e6) as u64;
    let bar = indicatif::ProgressBar::new((max_us / 1_000_000).max(1));
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} simulated {pos} s  {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    let mut finished_at: Option<u64> = None;
    loop {
        let t = vehicle.time_us();
        for out in vehicle.tick() {
            if let Some(f) = vehicle.encode(&out) {
                w.write_frame(boot + t, f.bytes()).map_err(out_err)?;
            }
        }
        if t.is_multiple_of(1_000_000) {
            bar.set_position(t / 1_000_000);
            if let Some(s) = vehicle.last_sample() {
                bar.set_message(s.step_kind);
            }
        }
        if vehicle.finished() {
            let done = *finished_at.get_or_insert(t);
            if (t - done) as f64 >= linger * 1e6 {
                break;
            }
        }
        if t > max_us {
            break;
        }
    }
    bar.finish_and_clear();
    let frames = w.records();
    w.finish().map_err(out_err)?;
    Ok(RunSummary {
        flight_complete: vehicle.finished(),
        interrupted: false,
        sim_time_s: vehicle.time_us() as f64 / 1e6,
        frames_sent: frames,
        frames_received: 0,
        frames_dropped: 0,
        crc_errors: 0,
        parse_errors: 0,
        signature_errors: 0,
    })
}

//! The `wing_deploy_sim` node: the spanwise morphing wing's deployment (paper sections 2.1, 2.3,
//! 3; models in [`morphwing_wing`]) run live on ROS 2.
//!
//! - Publishes `deployment_state` (morphwing_msgs/WingDeploymentState, default QoS), `span`
//!   (morphwing_msgs/WingSpan, default QoS) and `lock_status` (morphwing_msgs/LockStatus,
//!   latched QoS) in its namespace (default `/wing`).
//! - Waits STOWED until released by the service `deploy` (std_srvs/Trigger), by a message on
//!   `release` (std_msgs/Empty; the MAVLink bridge publishes `/wing/release`), or after
//!   `auto_release_after` seconds. A second release is refused with a reason.
//! - The deployment is computed once, when the node starts or a model parameter changes (the
//!   models are deterministic), and sampled on the node's clock (system time, or `/clock` with
//!   `use_sim_time`) scaled by `realtime_factor`; lock states flip exactly at the computed lock
//!   instants, and LockStatus is published at each of them.
//! - Parameters: `model` (paper-chain, nonlinear, coupled), `units`, `config` (a wing YAML file;
//!   empty for the built-in defaults), `rate_hz` (while deploying, default 1000 Hz: a 0.2 s
//!   deployment is resolved by 200 states), `idle_rate_hz` (stowed or locked, 2 Hz),
//!   `realtime_factor`, `auto_release_after` (s, negative = never), `frame_id`.

use std::sync::Arc;
use std::time::Duration;

use futures::StreamExt;
use morphwing_msgs::builtin_interfaces::msg::Time;
use morphwing_msgs::msg::{LockStatus, UnitState, WingDeploymentState, WingSpan};
use morphwing_msgs::std_msgs::msg::{Empty, Header};
use morphwing_msgs::std_srvs::srv::{Trigger, Trigger_Response};
use morphwing_ros::{NodeSpec, ParamDecl, ParamValue, RosArgs, RosNode, qos};
use morphwing_wing::{Deployment, LockState, Model, SimOptions, Snapshot, WingParams, WingPhase};
use tokio::sync::mpsc;
use tracing::{info, warn};

/// Errors of the node.
#[derive(Debug, thiserror::Error)]
pub enum DeploySimError {
    /// Plumbing or DDS error.
    #[error(transparent)]
    Ros(#[from] morphwing_ros::RosError),
    /// The wing model rejected its parameters.
    #[error(transparent)]
    Wing(#[from] morphwing_wing::WingError),
    /// Signal handling could not be set up.
    #[error("signal handling: {0}")]
    Io(#[from] std::io::Error),
}

/// Command-line options of `morphwing node wing-deploy-sim` (the same settings are ROS
/// parameters; an option given here is the parameter's starting value, `-p` wins over it).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct DeploySimArgs {
    /// Deployment model: paper-chain, nonlinear or coupled.
    #[arg(long)]
    pub model: Option<String>,
    /// Number of units of the morphing segment.
    #[arg(long)]
    pub units: Option<i64>,
    /// Wing parameter YAML file (defaults: crates/wing-model/config/wing.yaml).
    #[arg(long)]
    pub config: Option<String>,
    /// Release the wing this many seconds after start (negative: wait for a release).
    #[arg(long)]
    pub auto_release_after: Option<f64>,
}

/// Default model: `coupled`, the model with the units' own nonlinear dynamics in series.
pub const DEFAULT_MODEL: &str = "coupled";
/// Default unit count: the five-unit morphing segment of the paper's Figure 5.
pub const DEFAULT_UNITS: i64 = 5;
/// Default publish rate while deploying, Hz: 1000 Hz gives 200 states across a 0.2 s
/// deployment (the issue asks for at least 500 Hz).
pub const DEFAULT_RATE_HZ: f64 = 1000.0;
/// Default publish rate when stowed or locked, Hz.
pub const DEFAULT_IDLE_RATE_HZ: f64 = 2.0;

fn spec(args: &DeploySimArgs) -> NodeSpec {
    NodeSpec::new("wing_deploy_sim", "/wing")
        .param(
            ParamDecl::new(
                "model",
                ParamValue::String(args.model.clone().unwrap_or_else(|| DEFAULT_MODEL.into())),
                "deployment model: paper-chain, nonlinear or coupled",
            )
            .check(|v| match v.as_str().map(str::parse::<Model>) {
                Some(Ok(_)) => Ok(()),
                _ => Err("must be paper-chain, nonlinear or coupled".into()),
            }),
        )
        .param(
            ParamDecl::new(
                "units",
                ParamValue::Integer(args.units.unwrap_or(DEFAULT_UNITS)),
                "number of units (1 = root ... N = tip)",
            )
            .check(|v| match v.as_i64() {
                Some(n) if (1..=64).contains(&n) => Ok(()),
                _ => Err("must be an integer 1..=64".into()),
            }),
        )
        .param(ParamDecl::new(
            "config",
            ParamValue::String(args.config.clone().unwrap_or_default()),
            "wing parameter YAML file; empty for the built-in defaults",
        ))
        .param(ParamDecl::positive(
            "rate_hz",
            DEFAULT_RATE_HZ,
            "publish rate while deploying [Hz]",
        ))
        .param(ParamDecl::positive(
            "idle_rate_hz",
            DEFAULT_IDLE_RATE_HZ,
            "publish rate when stowed or deployed [Hz]",
        ))
        .param(ParamDecl::positive(
            "realtime_factor",
            1.0,
            "simulated seconds per second of the node's clock [1]",
        ))
        .param(ParamDecl::new(
            "auto_release_after",
            ParamValue::Double(args.auto_release_after.unwrap_or(-1.0)),
            "release this long after start [s]; negative: wait for /wing/release or the deploy service",
        ))
        .param(ParamDecl::new(
            "frame_id",
            ParamValue::String("wing_root".into()),
            "frame_id of the published headers (the wing root rib frame)",
        ))
}

/// Computes the deployment for the node's current parameters.
fn compute(node: &RosNode) -> Result<(Deployment, WingParams), DeploySimError> {
    let model: Model = node
        .param_string("model")?
        .parse()
        .map_err(|e| morphwing_ros::RosError::Config(format!("model: {e}")))?;
    let units = node.param_i64("units")? as usize;
    let config = node.param_string("config")?;
    let params = if config.is_empty() {
        WingParams::default()
    } else {
        WingParams::from_yaml_file(&config)?
    };
    let dep = morphwing_wing::simulate(&params, model, units, SimOptions { lock: true })?;
    info!(
        "{} model, {} units: fully deployed {}",
        model.as_str(),
        units,
        dep.fully_deployed_time_s
            .map(|t| format!("{t:.4} s after release"))
            .unwrap_or_else(|| "never".into())
    );
    for u in &dep.units {
        info!(
            "  unit {}: {} at {} (kinetic energy {} vs snap-fit {:.3e} J)",
            u.index,
            u.lock_state.as_str(),
            u.lock_time_s
                .map(|t| format!("{t:.6} s"))
                .unwrap_or("-".into()),
            u.lock_kinetic_energy_j
                .map(|e| format!("{e:.3e} J"))
                .unwrap_or("-".into()),
            u.snap_fit_energy_j
        );
    }
    Ok((dep, params))
}

fn lock_code(s: LockState) -> u8 {
    match s {
        LockState::Unlocked => UnitState::UNLOCKED,
        LockState::Locked => UnitState::LOCKED,
        LockState::LockFailed => UnitState::LOCK_FAILED,
    }
}

fn phase_code(p: WingPhase) -> u8 {
    match p {
        WingPhase::Stowed => WingDeploymentState::STOWED,
        WingPhase::Deploying => WingDeploymentState::DEPLOYING,
        WingPhase::DeployedLocked => WingDeploymentState::DEPLOYED_LOCKED,
        WingPhase::Fault => WingDeploymentState::FAULT,
    }
}

/// The three messages the node publishes for one state of the wing.
pub struct Outputs {
    /// `deployment_state`.
    pub state: WingDeploymentState,
    /// `span`.
    pub span: WingSpan,
    /// `lock_status`.
    pub lock: LockStatus,
}

/// The messages for the wing `t` seconds after release (`None`: still stowed), sampling `dep`
/// into the reusable `snap`.
pub fn messages_at(
    dep: &Deployment,
    snap: &mut Snapshot,
    t: Option<f64>,
    header: Header,
) -> Outputs {
    let released = t.is_some();
    // Before release the library gives the folded state at t < 0.
    dep.sample_into(t.unwrap_or(-1.0), snap);
    let tt = t.unwrap_or(0.0);
    let phase = if released {
        snap.phase
    } else {
        WingPhase::Stowed
    };
    let units: Vec<UnitState> = snap
        .units
        .iter()
        .zip(&dep.units)
        .map(|(u, r)| {
            let locked_now = released && r.lock_time_s.is_some_and(|lt| lt <= tt);
            UnitState {
                index: u.index as u16,
                theta: u.theta_rad,
                theta_rate: u.theta_rate_rad_s,
                rib_spacing: u.rib_spacing_m,
                lock_state: if released {
                    lock_code(u.lock_state)
                } else {
                    UnitState::UNLOCKED
                },
                lock_time: if locked_now {
                    r.lock_time_s.unwrap_or(f64::NAN)
                } else {
                    f64::NAN
                },
                lock_kinetic_energy: if locked_now {
                    r.lock_kinetic_energy_j.unwrap_or(f64::NAN)
                } else {
                    f64::NAN
                },
            }
        })
        .collect();
    let locked_count = units
        .iter()
        .filter(|u| u.lock_state == UnitState::LOCKED)
        .count();
    let lock = LockStatus {
        header: header.clone(),
        unit_count: units.len() as u16,
        locked_count: locked_count as u16,
        released,
        all_locked: locked_count == units.len(),
        lock_state: units.iter().map(|u| u.lock_state).collect(),
        lock_time: units.iter().map(|u| u.lock_time).collect(),
        lock_kinetic_energy: units.iter().map(|u| u.lock_kinetic_energy).collect(),
        snap_fit_energy: dep.units.iter().map(|r| r.snap_fit_energy_j).collect(),
    };
    let span = WingSpan {
        header: header.clone(),
        rib_spacing: units.iter().map(|u| u.rib_spacing).collect(),
        morphing_segment_length: snap.morphing_segment_length_m,
        semi_span: snap.semi_span_m,
        extension_fraction: snap.extension_fraction,
    };
    let state = WingDeploymentState {
        header,
        phase: phase_code(phase),
        time_since_release: tt,
        morphing_segment_length: snap.morphing_segment_length_m,
        semi_span: snap.semi_span_m,
        span_ratio: snap.span_ratio,
        model: dep.model.as_str().to_string(),
        units,
    };
    Outputs { state, span, lock }
}

enum Release {
    Service(tokio::sync::oneshot::Sender<Trigger_Response>),
    Topic,
    Auto,
}

/// Runs the node until SIGINT/SIGTERM.
pub async fn run(args: DeploySimArgs, ros_args: RosArgs) -> Result<(), DeploySimError> {
    let mut node = RosNode::new(spec(&args), &ros_args)?;
    node.start()?;
    let state_pub =
        node.publisher::<WingDeploymentState>("deployment_state", &qos::default_profile())?;
    let span_pub = node.publisher::<WingSpan>("span", &qos::default_profile())?;
    let lock_pub = node.publisher::<LockStatus>("lock_status", &qos::latched())?;
    let release_sub = node.subscription::<Empty>("release", &qos::default_profile())?;
    let server = Arc::new(node.service::<Trigger>("deploy")?);
    let responder = node.responder();
    let mut changes = node
        .take_param_changes()
        .ok_or_else(|| morphwing_ros::RosError::Config("parameter changes taken twice".into()))?;
    let shutdown = morphwing_ros::shutdown::Shutdown::on_signals()?;

    let (rel_tx, mut rel_rx) = mpsc::unbounded_channel::<Release>();
    // Release by topic.
    {
        let tx = rel_tx.clone();
        tokio::spawn(async move {
            let mut s = Box::pin(release_sub.async_stream());
            while let Some(m) = s.next().await {
                if m.is_ok() {
                    let _ = tx.send(Release::Topic);
                }
            }
        });
    }
    // Release by service: the main loop answers.
    {
        let tx = rel_tx.clone();
        let server = Arc::clone(&server);
        tokio::spawn(async move {
            let mut reqs = server.receive_request_stream();
            while let Some(r) = reqs.next().await {
                match r {
                    Ok((id, _req)) => {
                        let (otx, orx) = tokio::sync::oneshot::channel();
                        let _ = tx.send(Release::Service(otx));
                        let resp = orx.await.unwrap_or(Trigger_Response {
                            success: false,
                            message: "node shutting down".into(),
                        });
                        if let Err(e) = responder.respond(&server, id, resp).await {
                            warn!("deploy service response: {e}");
                        }
                    }
                    Err(e) => warn!("deploy service request: {e:?}"),
                }
            }
        });
    }

    let (mut dep, _params) = compute(&node)?;
    let mut snap = dep.sample(-1.0);
    let clock = node.clock().clone();
    let start_ns = clock.now_ns();
    let mut release_ns: Option<i64> = None;
    let mut last_locks: Vec<u8> = Vec::new();
    let mut last_released = false;
    let mut rate_hz = node.param_f64("rate_hz")?;
    let mut idle_hz = node.param_f64("idle_rate_hz")?;
    let mut rtf = node.param_f64("realtime_factor")?;
    let mut auto_after = node.param_f64("auto_release_after")?;
    let frame_id = node.param_string("frame_id")?;
    info!(
        "STOWED; release with {}/deploy, a message on {}, or auto_release_after",
        node.fully_qualified_name()
            .rsplit_once('/')
            .map(|(ns, _)| ns)
            .unwrap_or(""),
        node.resolve("release")?
    );

    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / idle_hz));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut current_period = 1.0 / idle_hz;
    loop {
        tokio::select! {
            _ = shutdown.wait() => break,
            _ = tick.tick() => {}
            Some(r) = rel_rx.recv() => {
                let now = clock.now_ns();
                let reply = if let Some(rn) = release_ns {
                    let t = (now - rn) as f64 * 1e-9 * rtf;
                    let what = if dep.fully_deployed_time_s.is_some_and(|f| t >= f) { "deployed" } else { "deploying" };
                    Err(format!("already released {t:.3} s ago (wing {what}); a wing deploys once"))
                } else {
                    release_ns = Some(now);
                    let how = match &r { Release::Service(_) => "deploy service", Release::Topic => "release topic", Release::Auto => "auto_release_after" };
                    info!("released by the {how}");
                    Ok(())
                };
                match r {
                    Release::Service(tx) => {
                        let resp = match &reply {
                            Ok(()) => Trigger_Response { success: true, message: "wing released; deploying".into() },
                            Err(m) => Trigger_Response { success: false, message: m.clone() },
                        };
                        let _ = tx.send(resp);
                    }
                    _ => if let Err(m) = reply { warn!("release refused: {m}") },
                }
            }
            Some(c) = changes.recv() => {
                match c.name.as_str() {
                    "rate_hz" => rate_hz = c.value.as_f64().unwrap_or(rate_hz),
                    "idle_rate_hz" => idle_hz = c.value.as_f64().unwrap_or(idle_hz),
                    "realtime_factor" => {
                        if release_ns.is_some() { warn!("realtime_factor changes after the release take effect from now"); }
                        if let (Some(rn), Some(new)) = (release_ns, c.value.as_f64()) {
                            // keep the simulated time continuous
                            let now = clock.now_ns();
                            let t = (now - rn) as f64 * rtf;
                            release_ns = Some(now - (t / new) as i64);
                            rtf = new;
                        } else if let Some(new) = c.value.as_f64() { rtf = new; }
                    }
                    "auto_release_after" => auto_after = c.value.as_f64().unwrap_or(auto_after),
                    "model" | "units" | "config" => {
                        if release_ns.is_some() {
                            warn!("{} changed after the release: the running deployment is kept", c.name);
                        } else {
                            match compute(&node) {
                                Ok((d, _)) => { dep = d; snap = dep.sample(-1.0); last_locks.clear(); }
                                Err(e) => warn!("{} = {}: {e}", c.name, c.value),
                            }
                        }
                    }
                    _ => {}
                }
            }
        }
        let now = clock.now_ns();
        if release_ns.is_none() && auto_after >= 0.0 && (now - start_ns) as f64 * 1e-9 >= auto_after
        {
            let _ = rel_tx.send(Release::Auto);
        }
        let t = release_ns.map(|rn| ((now - rn) as f64 * 1e-9 * rtf).max(0.0));
        let header = Header {
            stamp: Time::from_nanos(now),
            frame_id: frame_id.clone(),
        };
        let out = messages_at(&dep, &mut snap, t, header);
        if let Err(e) = state_pub.publish(out.state.clone()) {
            warn!("deployment_state: {e:?}");
        }
        if let Err(e) = span_pub.publish(out.span) {
            warn!("span: {e:?}");
        }
        if out.lock.lock_state != last_locks
            || out.lock.released != last_released
            || last_locks.is_empty()
        {
            for (i, (&new, &old)) in out
                .lock
                .lock_state
                .iter()
                .zip(last_locks.iter().chain(std::iter::repeat(&0)))
                .enumerate()
            {
                if new != old {
                    let e = &dep.units[i];
                    info!(
                        "unit {} {} at {:.6} s (kinetic energy {:.3e} J, snap-fit {:.3e} J)",
                        i + 1,
                        if new == UnitState::LOCKED {
                            "LOCKED"
                        } else {
                            "LOCK_FAILED"
                        },
                        e.lock_time_s.unwrap_or(f64::NAN),
                        e.lock_kinetic_energy_j.unwrap_or(f64::NAN),
                        e.snap_fit_energy_j
                    );
                }
            }
            last_locks = out.lock.lock_state.clone();
            last_released = out.lock.released;
            if out.lock.all_locked {
                info!(
                    "DEPLOYED_LOCKED: every unit locked, semi-span {:.4} m",
                    out.state.semi_span
                );
            }
            if let Err(e) = lock_pub.publish(out.lock) {
                warn!("lock_status: {e:?}");
            }
        }
        // Rate: fast while deploying, slow otherwise.
        let deploying = out.state.phase == WingDeploymentState::DEPLOYING;
        let period = if deploying {
            1.0 / rate_hz
        } else {
            1.0 / idle_hz
        };
        // Wake up exactly at the next lock instant too, so lock status goes out on time.
        let mut wait = period;
        if let Some(tt) = t {
            if let Some(next) = dep
                .units
                .iter()
                .filter_map(|u| u.lock_time_s)
                .filter(|&lt| lt > tt)
                .reduce(f64::min)
            {
                wait = wait.min(((next - tt) / rtf).max(1e-4));
            }
        } else if auto_after >= 0.0 {
            let left = auto_after - (now - start_ns) as f64 * 1e-9;
            if left > 0.0 {
                wait = wait.min(left);
            }
        }
        if (wait - current_period).abs() > 1e-9 || wait < period {
            tick = tokio::time::interval_at(
                tokio::time::Instant::now() + Duration::from_secs_f64(wait),
                Duration::from_secs_f64(period),
            );
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            current_period = if wait < period { -1.0 } else { period };
        }
    }
    info!("shutting down");
    Ok(())
}

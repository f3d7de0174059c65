//! `morphwing`: the command line of the morphwing flight-platform integration stack.
//!
//! Every node runs as `morphwing node <name> [options] [--ros-args ...]`; the other subcommands
//! are tools (simulation, recording, replay, reports, launch, monitor). Our own options stay in
//! front of `--ros-args`.

use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "morphwing",
    version,
    about = "ROS 2 flight-platform integration stack for the UAV with the spanwise morphing wing",
    long_about = None,
    after_help = "ROS arguments go after --ros-args, as with any ROS 2 node: \
                  -r from:=to, -r __ns:=/ns, -r __node:=name, -p name:=value, \
                  --params-file FILE, --log-level LEVEL."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a node.
    #[command(subcommand)]
    Node(NodeCommand),
    /// Simulations without ROS.
    #[command(subcommand)]
    Sim(SimCommand),
    /// Record topics to a rosbag2-compatible MCAP bag, with the live loads monitor.
    Record(Box<morphwing_recorder::RecordArgs>),
    /// Play bags into ROS 2 with their original timing.
    Play(morphwing_player::PlayArgs),
    /// Show what a bag holds, like `ros2 bag info`.
    Info(morphwing_player::InfoArgs),
    /// Report on a bag, an .mcap file or a MAVLink .tlog: loads against the limits, deployment,
    /// link statistics.
    Report(morphwing_report::ReportArgs),
    /// Convert a .tlog to a bag, or a bag's /uav/mavlink/from back to a .tlog.
    Convert(morphwing_player::ConvertArgs),
    /// Bag maintenance.
    #[command(subcommand)]
    Bag(BagCommand),
    /// Start a set of nodes from a launch configuration.
    Launch(morphwing_launch::LaunchArgs),
    /// Live terminal dashboard of a flight test.
    Monitor(morphwing_monitor::MonitorArgs),
}

#[derive(Subcommand)]
enum BagCommand {
    /// Rebuild a fully indexed bag and its metadata.yaml from what is on disk (after a crash).
    Recover(morphwing_recorder::RecoverArgs),
}

#[derive(Subcommand)]
enum NodeCommand {
    /// The wing deployment simulation: deployment state, span and lock status on ROS 2.
    WingDeploySim(morphwing_wing_deploy_sim::DeploySimArgs),
    /// The simulated flight-test UAV: a MAVLink 2 vehicle flying the paper's flight test.
    UavSim(morphwing_uav_sim::Args),
    /// The MAVLink bridge: vehicle telemetry into ROS 2, link health, wing deploy command.
    MavlinkBridge(morphwing_mavlink_bridge::BridgeArgs),
    /// The recorder (as `morphwing record`).
    Recorder(Box<morphwing_recorder::RecordArgs>),
}

#[derive(Subcommand)]
enum SimCommand {
    /// Simulate a wing deployment (paper-chain, nonlinear or coupled model).
    Deploy(morphwing_wing::cli::DeployArgs),
}

fn main() -> ExitCode {
    match real_main() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("morphwing: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the async runtime")
}

fn real_main() -> Result<ExitCode> {
    let (args, ros_args) = morphwing_ros::split_ros_args(std::env::args())?;
    let cli = Cli::parse_from(args);
    morphwing_ros::logging::init(Some(&ros_args), "info");
    match cli.command {
        Command::Node(NodeCommand::WingDeploySim(a)) => {
            runtime()?.block_on(morphwing_wing_deploy_sim::run(a, ros_args))?;
        }
        Command::Node(NodeCommand::UavSim(a)) => {
            let summary = runtime()?.block_on(morphwing_uav_sim::run(a))?;
            tracing::info!("{summary:?}");
        }
        Command::Node(NodeCommand::MavlinkBridge(a)) => {
            runtime()?.block_on(morphwing_mavlink_bridge::run(a, ros_args))?;
        }
        Command::Node(NodeCommand::Recorder(a)) | Command::Record(a) => {
            runtime()?.block_on(morphwing_recorder::run_record(*a, ros_args))?;
        }
        Command::Sim(SimCommand::Deploy(a)) => {
            let mut out = std::io::stdout().lock();
            morphwing_wing::cli::run_deploy(&a, &mut out)?;
        }
        Command::Play(a) => runtime()?.block_on(morphwing_player::run_play(a, ros_args))?,
        Command::Info(a) => morphwing_player::run_info(a, &mut std::io::stdout().lock())?,
        Command::Report(a) => morphwing_report::run_report(a, &mut std::io::stdout().lock())?,
        Command::Convert(a) => morphwing_player::run_convert(a, &mut std::io::stdout().lock())?,
        Command::Bag(BagCommand::Recover(a)) => {
            morphwing_recorder::run_recover(a, &mut std::io::stdout().lock())?
        }
        Command::Launch(a) => {
            let code = runtime()?.block_on(morphwing_launch::run_launch(a))?;
            return Ok(ExitCode::from(code.clamp(0, 255) as u8));
        }
        Command::Monitor(a) => runtime()?.block_on(morphwing_monitor::run_monitor(a, ros_args))?,
    }
    Ok(ExitCode::SUCCESS)
}

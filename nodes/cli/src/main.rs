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
}

#[derive(Subcommand)]
enum NodeCommand {
    /// The wing deployment simulation: deployment state, span and lock status on ROS 2.
    WingDeploySim(morphwing_wing_deploy_sim::DeploySimArgs),
    /// The simulated flight-test UAV: a MAVLink 2 vehicle flying the paper's flight test.
    UavSim(morphwing_uav_sim::Args),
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
        Command::Sim(SimCommand::Deploy(a)) => {
            let mut out = std::io::stdout().lock();
            morphwing_wing::cli::run_deploy(&a, &mut out)?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

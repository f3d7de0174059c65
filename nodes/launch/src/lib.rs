//! `morphwing launch FILE [--set KEY=VALUE ...] [NAME:=VALUE ...] [--dry-run [--json]]`: starts
//! a set of nodes from a YAML launch configuration as separate processes, prefixes every line
//! of their output with the node's name, restarts crashed nodes per their policy, and stops them
//! in reverse start order on Ctrl-C, SIGTERM or the end of a node marked `on_exit: shutdown`. The
//! exit code is 0 when every node ended well, 1 otherwise. The shipped configurations are in
//! `launch-configs/` (see its README.md, which also describes their ROS 2 XML twins).
//!
//! # The configuration
//!
//! ```yaml
//! name: flight_test_sim                  # default: the file name
//! description: one line shown by --dry-run
//! variables:                             # defaults; --set NAME=VALUE (or NAME:=VALUE) overrides
//!   speedup: "1.0"
//!   bag: ${bags_dir}/flight_${stamp}     # variables may use other variables
//!   port: {default: "14550", description: "UDP port of the bridge"}
//! ros_domain: 7                          # default: the caller's ROS_DOMAIN_ID
//! environment: {RUST_LOG: info}          # for every node
//! nodes:
//!   - name: wing_deploy_sim              # output label and ROS node name (-r __node:=)
//!     node: wing-deploy-sim              # wing-deploy-sim | mavlink-bridge | uav-sim | recorder
//!     args: [--units, "5"]               # after `morphwing node wing-deploy-sim`
//!     namespace: /wing                   # -r __ns:=/wing
//!     parameters: {realtime_factor: 1.0} # -p realtime_factor:=1.0 (in order)
//!     params_file: ${config_dir}/wing.yaml   # --params-file
//!     remaps: {release: /uav/release}    # -r release:=/uav/release
//!     environment: {RUST_LOG: debug}
//!     ros_domain: 8                      # this node only
//!     ready_when: {log: "STOWED"}        # or started | exited | {delay: 2.0}; timeout_s: 60
//!     respawn: {policy: on-failure, max_restarts: 3, delay_s: 1.0}   # or never | always
//!     on_exit: ignore                    # or shutdown: its end stops the launch
//!     stop: {signal: SIGINT, grace_s: 5, term_grace_s: 5}
//!   - name: player
//!     command: [play, "${bag}", --clock] # a morphwing subcommand, or any program
//!     depends_on: [wing_deploy_sim]      # or {node: NAME, ready_when: ...} for this edge only
//!     enabled: true
//!     cwd: /tmp
//! ```
//!
//! - Unknown keys are refused; every error names the file, the line and column (or the `--set`
//!   argument) and the key path, e.g.
//!   `flight_test_sim.yaml:31:7: nodes[3] (recorder).stop.grace: unknown key ...`.
//! - `${name}` substitutes a variable in any value (not in keys), also in numbers and booleans:
//!   `grace_s: ${grace}`. Built-ins: `${config_dir}` (the configuration's directory),
//!   `${config_file}`, `${launch_stamp}` (local time `YYYY_MM_DD-HH_MM_SS`, rosbag2's bag-name
//!   format). `${env:NAME}` and `${env:NAME:-default}` read the environment. `$${` is a literal
//!   `${`.
//! - Scalars are typed by the key they are given to: `args: [--units, 5]` is the string "5";
//!   `parameters` keep what was written (`5` an integer, `'5'` a string, `5.0` a double).
//! - `--set NAME=VALUE` sets a variable; `--set NODE.KEY.KEY=VALUE` sets a field of a node
//!   (VALUE is YAML: `--set recorder.stop={grace_s: 90}`, `--set bridge.enabled=false`);
//!   `--set NODE.args+=[--verbose]` appends to a list; `--set environment.RUST_LOG=debug` and
//!   `--set ros_domain=9` change the top level. `NAME:=VALUE` after the file is `--set NAME=VALUE`
//!   (as `ros2 launch` takes arguments).
//! - `command:` starting with a morphwing subcommand (`node`, `record`, `play`, `monitor`,
//!   `report`, `info`, `convert`, `bag`, `sim`) runs the morphwing executable; anything else is
//!   a program (found on `PATH`, or a path relative to the launcher's working directory; use
//!   `${config_dir}` for paths next to the configuration). ROS arguments (`--ros-args -r
//!   __node:=NAME ...`) are added for morphwing's ROS nodes (every `node:` but `uav-sim`, and
//!   `record`, `play`, `monitor`) and for programs marked `ros_node: true`; `namespace`,
//!   `parameters`, `params_file` and `remaps` on anything else are refused.
//! - The morphwing executable is the running one (`std::env::current_exe()`), or
//!   `$MORPHWING_EXE`.
//!
//! # Start, readiness and output
//!
//! Nodes start in dependency order (file order otherwise); a node starts when each of its
//! `depends_on` is ready: `started` (default) as soon as its process runs, `{log: REGEX}` when
//! it printed a matching line (stdout or stderr, colour codes removed; default `timeout_s` 60,
//! [`config::DEFAULT_READY_TIMEOUT_S`]), `{delay: S}` S seconds after its start, `exited` when
//! it ended with status 0. A dependency not ready within its `timeout_s`, or ended before it
//! was ready, stops the launch as failed. Disabled dependencies (`enabled: false`) are ignored.
//!
//! Every line a child writes on stdout or stderr goes to the launcher's stdout as `[name] line`
//! (whole lines, one write each, so lines never interleave; lines longer than 64 KiB are cut),
//! the launcher's own lines as `[launch] ...`. Colour when stdout is a terminal (`--color
//! always|never|auto`); without colour the children get `NO_COLOR=1` and
//! `RCUTILS_COLORIZED_OUTPUT=0` and any colour codes they print anyway are removed. Children
//! also get `PYTHONUNBUFFERED=1` (Python nodes' prints arrive as they are made). A node's own
//! `environment` overrides these.
//!
//! Each child runs in a process group of its own, so the terminal's Ctrl-C reaches only the
//! launcher, which then stops the nodes in order; signals go to the child's whole group, and
//! processes a child leaves in its group when it exits are killed. On Linux a child gets SIGTERM
//! if the launcher dies (`PR_SET_PDEATHSIG`).
//!
//! # Ending
//!
//! - A node exiting on its own: restarted per `respawn` (after `delay_s`, counting restarts;
//!   `on-failure` restarts after a non-zero status or a signal, `always` after any end). A node
//!   that ends after `max_restarts` restarts fails and stops the launch. A node with `on_exit:
//!   shutdown` stops the launch when it ends (the simulated UAV after landing). Others just end.
//! - Stopping (Ctrl-C, SIGTERM, SIGHUP, `on_exit: shutdown`, a failure above): nodes not started
//!   are not started; running ones are stopped one at a time in reverse start order: `signal`
//!   (default SIGINT), `grace_s` to exit, then SIGTERM and `term_grace_s`, then SIGKILL (with
//!   `signal: SIGTERM`: `grace_s`, then SIGKILL). A second Ctrl-C sends SIGTERM to every node
//!   still running; a third SIGKILL.
//! - A node ended well when it exited 0 on its own, or when the launcher stopped it and it exited
//!   0, 130 or 143 or died of the launcher's SIGINT/SIGTERM. Killed with SIGKILL, any other status,
//!   or not ready in time is a failure. The launcher prints one summary line per node and exits 0
//!   when every node ended well, 1 otherwise.
//!
//! `--dry-run` prints the processes that would start (command lines, environment additions,
//! order, readiness, respawn, stop), `--dry-run --json` the same as JSON ([`plan::Plan`]).

pub mod config;
pub mod de;
pub mod output;
pub mod plan;
pub mod supervise;
mod sys;
pub mod yaml;

use std::path::{Path, PathBuf};

pub use config::{Config, ConfigError, LoadOptions};
pub use plan::{Plan, Process};
pub use supervise::{LaunchSummary, Outcome};

/// The environment variable that names the morphwing executable the launcher runs for
/// morphwing's nodes and subcommands (default: the running executable).
pub const EXE_ENV: &str = "MORPHWING_EXE";

/// Errors of the launcher (a node that fails is not an error: it is in the exit code).
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// The configuration is wrong (names file, line and key).
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// A `NAME:=VALUE` argument is malformed.
    #[error("{}: launch argument `{arg}`: expected NAME:=VALUE (or --set NAME=VALUE)", file.display())]
    LaunchArgument {
        /// The configuration file.
        file: PathBuf,
        /// The argument as given.
        arg: String,
    },
    /// The morphwing executable could not be found.
    #[error("cannot find the morphwing executable that runs the nodes: {0} (set {EXE_ENV})")]
    Executable(std::io::Error),
    /// Signal handlers could not be installed.
    #[error("cannot install the signal handlers: {0}")]
    Signals(std::io::Error),
}

/// When to colour the output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ColorChoice {
    /// When stdout is a terminal.
    Auto,
    /// Always.
    Always,
    /// Never.
    Never,
}

/// Options of `morphwing launch`.
#[derive(Debug, Clone, clap::Args)]
pub struct LaunchArgs {
    /// The launch configuration (YAML), e.g. launch-configs/flight_test_sim.yaml.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// `NAME:=VALUE` launch arguments after the file, as `ros2 launch` takes them: the same as
    /// `--set NAME=VALUE`.
    #[arg(value_name = "NAME:=VALUE")]
    pub launch_args: Vec<String>,
    /// Override: NAME=VALUE sets a variable, NODE.KEY=VALUE a field of a node (VALUE is YAML),
    /// NODE.KEY+=VALUE appends to a list. Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print the processes that would be started (command lines, environment, order) and exit.
    #[arg(long)]
    pub dry_run: bool,
    /// With --dry-run: print JSON.
    #[arg(long, requires = "dry_run")]
    pub json: bool,
    /// Colour the output.
    #[arg(long, value_enum, default_value_t = ColorChoice::Auto)]
    pub color: ColorChoice,
}

/// The morphwing executable for the children: `$MORPHWING_EXE`, else the running executable.
pub fn morphwing_exe() -> Result<PathBuf, LaunchError> {
    match std::env::var_os(EXE_ENV) {
        Some(p) if !p.is_empty() => Ok(PathBuf::from(p)),
        _ => std::env::current_exe().map_err(LaunchError::Executable),
    }
}

/// Reads a configuration with `--set` overrides and returns what would be started.
pub fn load_plan(file: &Path, sets: &[String], morphwing: &Path) -> Result<Plan, LaunchError> {
    let cfg = Config::load(
        file,
        &LoadOptions {
            sets: sets.to_vec(),
            launch_stamp: sys::local_stamp(),
        },
    )?;
    Ok(Plan::build(&cfg, morphwing))
}

/// Runs a launch configuration; returns the process exit code (0 when every node ended well).
pub async fn run_launch(args: LaunchArgs) -> Result<i32, LaunchError> {
    let mut sets = args.set.clone();
    for a in &args.launch_args {
        match a.split_once(":=") {
            Some((k, v)) if !k.is_empty() => sets.push(format!("{k}={v}")),
            _ => {
                return Err(LaunchError::LaunchArgument {
                    file: args.file.clone(),
                    arg: a.clone(),
                });
            }
        }
    }
    let exe = morphwing_exe()?;
    let plan = load_plan(&args.file, &sets, &exe)?;
    if args.dry_run {
        let text = if args.json {
            plan.to_json() + "\n"
        } else {
            plan.to_text()
        };
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        let _ = out.write_all(text.as_bytes());
        let _ = out.flush();
        return Ok(0);
    }
    let color = match args.color {
        ColorChoice::Always => true,
        ColorChoice::Never => false,
        ColorChoice::Auto => sys::is_terminal(1),
    };
    let summary = supervise::supervise(plan, output::Output::new(color))
        .await
        .map_err(LaunchError::Signals)?;
    Ok(summary.exit_code)
}

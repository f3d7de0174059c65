//! The `morphwing sim deploy` command: arguments and the function that runs it.

use std::io::Write;
use std::path::PathBuf;

use tracing::info;

use crate::error::WingError;
use crate::model::Model;
use crate::output;
use crate::params::WingParams;
use crate::sim::{SimOptions, simulate_with_progress};

/// Arguments of `morphwing sim deploy`.
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct DeployArgs {
    /// Number of units in the morphing segment (at least 1); unit 1 is at the root, N at the tip.
    #[arg(long, value_name = "N")]
    pub units: usize,
    /// Deployment model.
    #[arg(long, value_enum)]
    pub model: Model,
    /// YAML parameter file: any subset of the fields of the crate's config/wing.yaml; the other
    /// fields keep their defaults.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Run without lock constraints and report each unit's first equilibrium time (the paper's
    /// free-system times for paper-chain).
    #[arg(long)]
    pub no_lock: bool,
    /// Print one JSON object to stdout instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write an SVG plot of angle (or displacement) against time for every unit, lock instants
    /// marked.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Write the time series as CSV.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<PathBuf>,
}

/// Runs `morphwing sim deploy`: loads the parameters, simulates, prints the JSON object or the
/// table to `stdout`, and writes the CSV and the plot if asked. Shows a spinner on stderr while
/// simulating if stderr is a terminal.
pub fn run_deploy(args: &DeployArgs, stdout: &mut dyn Write) -> Result<(), WingError> {
    let params = match &args.config {
        Some(path) => WingParams::from_yaml_file(path)?,
        None => WingParams::default(),
    };
    if args.units == 0 {
        return Err(WingError::InvalidRequest {
            field: "--units",
            message: "must be at least 1, got 0".into(),
        });
    }
    let bar =
        indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr());
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} simulating {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    let mut calls = 0u64;
    let mut progress = |t: f64| {
        calls += 1;
        if calls.is_multiple_of(512) {
            bar.set_message(format!("t = {t:.4} s"));
            bar.tick();
        }
    };
    let dep = simulate_with_progress(
        &params,
        args.model,
        args.units,
        SimOptions {
            lock: !args.no_lock,
        },
        &mut progress,
    )?;
    bar.finish_and_clear();
    info!(
        model = %dep.model,
        units = dep.n_units(),
        fully_deployed_s = ?dep.fully_deployed_time_s,
        steps = dep.stats.steps,
        "deployment simulated"
    );
    if args.json {
        output::write_json(&dep, stdout)?;
    } else {
        output::write_table(&dep, stdout)?;
    }
    stdout.flush().map_err(|e| WingError::Output {
        target: "stdout".into(),
        message: e.to_string(),
    })?;
    if let Some(path) = &args.csv {
        output::write_csv_file(&dep, path)?;
        info!(path = %path.display(), "CSV written");
    }
    if let Some(path) = &args.plot {
        output::write_svg(&dep, path)?;
        info!(path = %path.display(), "plot written");
    }
    Ok(())
}

//! `morphwing sim deploy` as a stand-alone example, for end-to-end checks:
//!
//! ```text
//! cargo run -p morphwing_wing --example deploy -- --units 5 --model coupled --json
//! ```

use clap::Parser;

/// Simulate the deployment of the morphing wing segment.
#[derive(Debug, Parser)]
#[command(name = "deploy")]
struct Cli {
    #[command(flatten)]
    args: morphwing_wing::cli::DeployArgs,
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let mut stdout = std::io::stdout().lock();
    morphwing_wing::cli::run_deploy(&cli.args, &mut stdout)?;
    Ok(())
}

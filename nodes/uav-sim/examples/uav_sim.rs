//! Standalone runner of the simulated UAV (what `morphwing node uav-sim` runs), for tests and
//! manual use: `cargo run --release -p morphwing_uav_sim --example uav_sim -- --url udpin:127.0.0.1:14550`.
//! Logs go to stderr (RUST_LOG filters, default info).

use clap::Parser;

#[derive(Parser)]
#[command(name = "uav_sim", version)]
struct Cli {
    #[command(flatten)]
    args: morphwing_uav_sim::Args,
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let summary = rt.block_on(morphwing_uav_sim::run(cli.args))?;
    tracing::info!(?summary, "done");
    Ok(())
}

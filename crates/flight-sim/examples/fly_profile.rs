//! Flies a profile without sockets and writes its samples as CSV.
//!
//! `cargo run -p morphwing_flight --example fly_profile -- [PROFILE.yaml|default|exceedance|gusts] [SEED] [EVERY_TICKS] > flight.csv`
//!
//! The events go to stderr, one per line.

use anyhow::Context;
use morphwing_flight::{Profile, fly_profile, sample};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let which = args.next().unwrap_or_else(|| "default".into());
    let seed: u64 = args
        .next()
        .map(|s| s.parse())
        .transpose()
        .context("SEED must be an integer")?
        .unwrap_or(1);
    let every: usize = args
        .next()
        .map(|s| s.parse())
        .transpose()
        .context("EVERY_TICKS must be an integer")?
        .unwrap_or(8);
    let profile = Profile::named(&which)?;
    let record = fly_profile(&profile, seed, every);
    for e in &record.events {
        eprintln!("{:9.3} {:?}", e.t_s, e.kind);
    }
    println!("{}", sample::CSV_HEADER);
    for s in &record.samples {
        println!("{}", sample::csv_row(s, profile.aircraft.mass_kg));
    }
    Ok(())
}

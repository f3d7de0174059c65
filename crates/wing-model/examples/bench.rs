//! Times `simulate` for a deployment of each model (used by tests/bench/wing/run.sh).
//!
//! ```text
//! cargo run --release -p morphwing_wing --example bench -- [UNITS] [SECONDS_PER_MODEL]
//! ```
//! Prints one JSON object: per model, the median / minimum wall time of one simulation, the
//! number of runs, integrator steps and right-hand-side evaluations, and the lock times.

use std::time::Instant;

use morphwing_wing::{simulate, Model, SimOptions, WingParams};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let units: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5);
    let budget: f64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(2.0);
    let params = WingParams::default();
    let mut out = serde_json::Map::new();
    for model in Model::ALL {
        let mut times = Vec::new();
        let start = Instant::now();
        let mut last = None;
        while start.elapsed().as_secs_f64() < budget || times.len() < 5 {
            let t0 = Instant::now();
            let d = simulate(&params, model, units, SimOptions { lock: true })?;
            times.push(t0.elapsed().as_secs_f64());
            last = Some(d);
        }
        let d = last.ok_or_else(|| anyhow::anyhow!("no run"))?;
        times.sort_by(f64::total_cmp);
        out.insert(
            model.to_string(),
            serde_json::json!({
                "median_s": times[times.len() / 2],
                "min_s": times[0],
                "runs": times.len(),
                "steps": d.stats.steps,
                "rhs_evaluations": d.stats.rhs_evaluations,
                "lock_times_s": d.units.iter().map(|u| u.lock_time_s).collect::<Vec<_>>(),
            }),
        );
    }
    println!("{}", serde_json::Value::Object(out));
    Ok(())
}

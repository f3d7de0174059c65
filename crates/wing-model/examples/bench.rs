//! Times `simulate` for a deployment of each model (used by tests/bench/wing/run.sh).
//!
//! ```text
//! cargo run --release -p morphwing_wing --example bench -- [UNITS] [SECONDS_PER_MODEL]
//! ```
//! Prints one JSON object: per model, the median / minimum wall time of one simulation, the
//! number of runs, integrator steps and right-hand-side evaluations, and the lock times.

use std::time::Instant;

use morphwing_wing::{Model, SimOptions, WingParams, simulate};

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
    // cost of one Deployment::sample_into (what a node sampling at >= 500 Hz pays)
    let d = simulate(&params, Model::Coupled, units, SimOptions { lock: true })?;
    let mut snap = d.sample(0.0);
    let end = d.output_end_s();
    let reps = 200_000;
    let t0 = Instant::now();
    let mut acc = 0.0;
    for k in 0..reps {
        d.sample_into(end * (k % 1000) as f64 / 1000.0, &mut snap);
        acc += snap.semi_span_m;
    }
    let per = t0.elapsed().as_secs_f64() / reps as f64;
    out.insert("sample_coupled_s".into(), serde_json::json!(per));
    out.insert("checksum".into(), serde_json::json!(acc));
    println!("{}", serde_json::Value::Object(out));
    Ok(())
}

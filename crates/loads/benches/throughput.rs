//! Throughput and memory of the loads analysis. A benchmark, not a test (it asserts nothing):
//!
//!     CARGO_TARGET_DIR=/work/target-loads cargo bench -p morphwing_loads --bench throughput
//!
//! Prints samples/s of `LoadAnalysis::push` per filter, the CSV reader + analysis rate in MB/s,
//! and the peak resident memory after 1 M and after 20 M samples (flat if streaming works).

use std::io::Write as _;
use std::time::Instant;

use morphwing_loads::{FilterSpec, Limits, LoadAnalysis, LoadSample, csv};

fn synthetic(i: u64) -> LoadSample {
    let t = i as f64 * 0.005; // 200 Hz
    let n = 1.0 + 0.4 * (t * 0.9).sin() + if i % 50_000 < 200 { 1.8 } else { 0.0 };
    LoadSample {
        t_s: t,
        n_z_raw: n,
        airspeed_mps: Some(18.0 + 3.0 * (t * 0.05).sin()),
    }
}

fn peak_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn run(filter: FilterSpec, n: u64) -> (f64, usize) {
    let mut a = LoadAnalysis::with_filter(Limits::paper(), filter);
    let t0 = Instant::now();
    let mut events = 0usize;
    for i in 0..n {
        match a.push(synthetic(i)) {
            Ok(e) => events += e.events.len(),
            Err(e) => panic!("bench sample rejected: {e}"),
        }
    }
    a.finish(n as f64 * 0.005);
    let dt = t0.elapsed().as_secs_f64();
    std::hint::black_box(a.report().summary());
    (n as f64 / dt, events)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--mem") {
        let n: u64 = args
            .get(i + 1)
            .and_then(|s| s.parse().ok())
            .unwrap_or(1_000_000);
        let start = peak_rss_kib();
        let (rate, _) = run(FilterSpec::LowPass { cutoff_hz: 5.0 }, n);
        println!(
            "peak RSS with {n} samples: {:?} KiB (process start {:?} KiB), {:.2} M samples/s",
            peak_rss_kib(),
            start,
            rate / 1e6
        );
        return;
    }
    println!(
        "machine: {} logical CPUs",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    let n = 5_000_000;
    for f in [
        FilterSpec::None,
        FilterSpec::LowPass { cutoff_hz: 5.0 },
        FilterSpec::MovingAverage { window_s: 0.1 },
    ] {
        let (rate, ev) = run(f, n);
        println!(
            "push, filter {f:<20}: {:>6.2} M samples/s ({ev} event messages)",
            rate / 1e6
        );
    }

    // CSV reader + analysis.
    let path = std::env::temp_dir().join(format!("mw-loads-bench-{}.csv", std::process::id()));
    {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&path).expect("temp file"));
        writeln!(w, "t_s,n_z,airspeed_mps").expect("write");
        for i in 0..2_000_000u64 {
            let s = synthetic(i);
            writeln!(
                w,
                "{},{},{}",
                s.t_s,
                s.n_z_raw,
                s.airspeed_mps.unwrap_or(0.0)
            )
            .expect("write");
        }
    }
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let t0 = Instant::now();
    let mut a = LoadAnalysis::new(Limits::paper());
    let mut rows = 0u64;
    for r in csv::open(&path).expect("open") {
        let r = r.expect("row");
        a.push(r.sample).expect("push");
        rows += 1;
    }
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "csv + analysis: {rows} rows, {:.1} MB in {dt:.2} s: {:.1} MB/s, {:.2} M rows/s",
        bytes as f64 / 1e6,
        bytes as f64 / 1e6 / dt,
        rows as f64 / dt / 1e6
    );
    let _ = std::fs::remove_file(&path);

    // Memory: peak RSS of a fresh process after 1 M and after 20 M samples.
    let exe = std::env::current_exe().expect("own path");
    for n in [1_000_000u64, 20_000_000] {
        let out = std::process::Command::new(&exe)
            .args(["--mem", &n.to_string()])
            .output()
            .expect("run self");
        print!("{}", String::from_utf8_lossy(&out.stdout));
    }
}

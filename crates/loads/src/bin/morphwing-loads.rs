//! `morphwing-loads`: the loads library on a CSV of samples (t, load, airspeed, wing state),
//! the V-n numbers, and the limits file. Bags and tlogs go through `morphwing report`, which
//! runs the same library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use morphwing_loads::{
    EventKind, FilterSpec, Limits, LoadAnalysis, LoadReport, VnDiagram, csv, profile,
};

#[derive(Parser)]
#[command(
    name = "morphwing-loads",
    version,
    about = "Load factor against the morphing wing's structural limits"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Args)]
struct LimitArgs {
    /// Limits YAML (default: the paper's, crates/loads/config/limits.yaml).
    #[arg(long)]
    limits: Option<PathBuf>,
    /// Filter before the comparison: none | lowpass:<cutoff Hz> | moving-average:<window s>
    /// (default: the limits file's monitor.filter, `none` in the paper defaults).
    #[arg(long)]
    filter: Option<FilterSpec>,
}

impl LimitArgs {
    fn load(&self) -> anyhow::Result<Limits> {
        let mut l = match &self.limits {
            Some(p) => Limits::from_yaml_file(p)?,
            None => Limits::paper(),
        };
        if let Some(f) = self.filter {
            l.monitor.filter = f;
        }
        Ok(l)
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// Evaluate a sample CSV and write the loads report (report.json, report.md, SVG plots).
    Report {
        /// Sample CSV: header with t_s, one of n_z | a_z_flu_mps2 | a_z_frd_mps2 | zacc_mg,
        /// optional airspeed_mps, wing_released + wing_all_locked.
        csv: PathBuf,
        #[command(flatten)]
        limits: LimitArgs,
        /// Directory to write report.json, report.md, load_factor.svg, vn_diagram.svg into.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print the report as one JSON object on stdout (otherwise markdown).
        #[arg(long)]
        json: bool,
        /// Skip bad lines (counted and logged) instead of stopping at the first.
        #[arg(long)]
        skip_bad_lines: bool,
    },
    /// Evaluate a sample CSV and print one CSV row per sample (the LoadFactor fields); the
    /// events go to --events as JSON lines (opening and closing messages).
    Evaluate {
        /// Sample CSV (as for `report`).
        csv: PathBuf,
        #[command(flatten)]
        limits: LimitArgs,
        /// Write the event messages here, one JSON object per line.
        #[arg(long)]
        events: Option<PathBuf>,
    },
    /// Check a profile: both limit load factors reached, none exceeded, and/or expected
    /// exceedances found. Exit status 1 if a check fails.
    Check {
        /// Sample CSV (as for `report`).
        csv: PathBuf,
        #[command(flatten)]
        limits: LimitArgs,
        /// Require n_max >= positive limit - tolerance, n_min <= negative limit + tolerance and
        /// no LIMIT_EXCEEDED / ULTIMATE_EXCEEDED / CRITICAL episode.
        #[arg(long)]
        reach_limits: bool,
        /// Require an episode KIND:PEAK (e.g. LIMIT_EXCEEDED:3.1), peak within the tolerance.
        #[arg(long = "expect")]
        expect: Vec<String>,
        /// Tolerance (g).
        #[arg(long, default_value_t = 0.05)]
        tolerance: f64,
    },
    /// Print the V-n diagram's numbers (and optionally draw it without flight points).
    Vn {
        #[command(flatten)]
        limits: LimitArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Write the diagram as SVG.
        #[arg(long)]
        svg: Option<PathBuf>,
    },
    /// Print the shipped limits YAML (with its sources), or validate a limits file.
    Limits {
        /// Validate this file instead and print the values it gives.
        #[arg(long)]
        check: Option<PathBuf>,
    },
}

fn run_csv(path: &Path, limits: Limits, skip_bad: bool) -> anyhow::Result<(LoadReport, u64)> {
    let size = std::fs::metadata(path)
        .with_context(|| format!("cannot read {}", path.display()))?
        .len();
    let pb = ProgressBar::new(size);
    pb.set_style(
        ProgressStyle::with_template("{bar:40} {bytes}/{total_bytes} {bytes_per_sec} {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut rows = csv::open(path)?;
    let mut a = LoadAnalysis::new(limits);
    let mut bad = 0u64;
    let mut n = 0u64;
    let mut failure: Option<anyhow::Error> = None;
    while let Some(row) = rows.next() {
        n += 1;
        if n.is_multiple_of(4096) {
            pb.set_position(rows.bytes_read());
        }
        let res: Result<(), String> = match row {
            Err(e) => Err(e.to_string()),
            Ok(r) => {
                if let Some(w) = r.wing {
                    a.set_wing_state(r.sample.t_s, w);
                }
                a.push(r.sample)
                    .map(|_| ())
                    .map_err(|e| format!("{}:{}: {e}", path.display(), r.line))
            }
        };
        if let Err(msg) = res {
            bad += 1;
            if skip_bad {
                tracing::warn!("skipped: {msg}");
            } else {
                failure = Some(anyhow::anyhow!(msg));
                break;
            }
        }
    }
    pb.finish_and_clear();
    let t_end = a.monitor().last_time_s().unwrap_or(0.0);
    a.finish(t_end);
    let report = a.into_report();
    if let Some(e) = failure {
        // Keep what was accepted: the caller writes the report, then fails.
        return Err(e.context(PartialReport(Box::new(report))));
    }
    Ok((report, bad))
}

/// The report of the samples accepted before a bad line (carried in the error's context).
struct PartialReport(Box<LoadReport>);

impl std::fmt::Display for PartialReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "stopped at a bad input line after {} samples (use --skip-bad-lines to go on)",
            self.0.summary().samples
        )
    }
}

impl std::fmt::Debug for PartialReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Display::fmt(self, f)
    }
}

fn evaluate(path: &Path, limits: Limits, events: Option<&Path>) -> anyhow::Result<()> {
    use std::io::Write as _;
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let mut ev_out = match events {
        Some(p) => Some(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))?,
        )),
        None => None,
    };
    writeln!(
        out,
        "t_s,n_z,n_z_raw,status,skeleton_stress_pa,skin_deflection_m,margin_of_safety_load,\
         margin_of_safety_skeleton,margin_of_safety_skin,margin_of_safety,wing_locked,airspeed_mps"
    )?;
    let mut a = LoadAnalysis::new(limits);
    let mut write_events = |evs: &[morphwing_loads::Event]| -> anyhow::Result<()> {
        if let Some(w) = ev_out.as_mut() {
            for e in evs {
                writeln!(w, "{}", serde_json::to_string(e)?)?;
            }
        }
        Ok(())
    };
    for row in csv::open(path)? {
        let r = row?;
        if let Some(w) = r.wing {
            a.set_wing_state(r.sample.t_s, w);
        }
        let e = a
            .push(r.sample)
            .with_context(|| format!("{}:{}", path.display(), r.line))?;
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{}",
            e.t_s,
            e.n_z,
            e.n_z_raw,
            e.status.name(),
            e.skeleton_stress,
            e.skin_deflection,
            e.margin_of_safety_load,
            e.margin_of_safety_skeleton,
            e.margin_of_safety_skin,
            e.margin_of_safety,
            e.wing_locked
                .map_or(String::new(), |b| u8::from(b).to_string()),
            opt(e.airspeed_mps)
        )?;
        write_events(&e.events)?;
    }
    let t_end = a.monitor().last_time_s().unwrap_or(0.0);
    let fin = a.finish(t_end);
    write_events(&fin)?;
    out.flush()?;
    Ok(())
}

fn emit(report: &LoadReport, out: Option<&Path>, json: bool) -> anyhow::Result<()> {
    if let Some(dir) = out {
        for p in report.write_files(dir)? {
            tracing::info!("wrote {}", p.display());
        }
    }
    if json {
        println!("{}", report.to_json());
    } else {
        println!("{}", report.to_markdown(None, None));
    }
    Ok(())
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("morphwing-loads: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Report {
            csv,
            limits,
            out,
            json,
            skip_bad_lines,
        } => {
            let l = limits.load()?;
            match run_csv(&csv, l, skip_bad_lines) {
                Ok((report, bad)) => {
                    emit(&report, out.as_deref(), json)?;
                    if bad > 0 {
                        eprintln!("morphwing-loads: skipped {bad} bad line(s)");
                    }
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    if let Some(p) = e.downcast_ref::<PartialReport>() {
                        emit(&p.0, out.as_deref(), json)?;
                    }
                    Err(e)
                }
            }
        }
        Cmd::Evaluate {
            csv,
            limits,
            events,
        } => {
            evaluate(&csv, limits.load()?, events.as_deref())?;
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Check {
            csv,
            limits,
            reach_limits,
            expect,
            tolerance,
        } => {
            let l = limits.load()?;
            let (report, _) = run_csv(&csv, l, false)?;
            let s = report.summary();
            let mut failures = Vec::new();
            if reach_limits
                && let Err(why) = profile::check_limits_reached_not_exceeded(&s, tolerance)
            {
                failures.extend(why);
            }
            for x in &expect {
                let Some((kind, peak)) = x.split_once(':') else {
                    bail!("--expect {x}: write KIND:PEAK, e.g. LIMIT_EXCEEDED:3.1");
                };
                let kind = match kind.to_ascii_uppercase().as_str() {
                    "WARNING" => EventKind::Warning,
                    "LIMIT_EXCEEDED" => EventKind::LimitExceeded,
                    "ULTIMATE_EXCEEDED" => EventKind::UltimateExceeded,
                    "CRITICAL" => EventKind::Critical,
                    other => bail!("--expect {x}: unknown kind `{other}`"),
                };
                let peak: f64 = peak
                    .parse()
                    .with_context(|| format!("--expect {x}: `{peak}` is not a number"))?;
                match profile::check_exceedance(&s, kind, peak, tolerance) {
                    Ok(e) => println!("found: {}", e.description),
                    Err(why) => failures.push(why),
                }
            }
            println!(
                "n_max {:?} g at {:?} s, n_min {:?} g at {:?} s, episodes {:?}",
                s.n_max, s.t_n_max_s, s.n_min, s.t_n_min_s, s.events_by_kind
            );
            if failures.is_empty() {
                println!("profile check passed");
                Ok(ExitCode::SUCCESS)
            } else {
                for f in &failures {
                    println!("FAILED: {f}");
                }
                Ok(ExitCode::from(1))
            }
        }
        Cmd::Vn { limits, json, svg } => {
            let l = limits.load()?;
            let d = VnDiagram::new(&l.aircraft, &l.load_factor);
            if json {
                println!("{}", serde_json::to_string_pretty(&d)?);
            } else {
                println!(
                    "W {:.3} N, W/S {:.2} Pa\nV_S1 {:.3} m/s, V_S,inv {:.3} m/s, V_A {:.3} m/s, \
                     V_C {:.3} m/s, V_D {:.3} m/s (EAS)\nmu {:.3}, K_g {:.4}\ngust n at V_C \
                     {:+.3} / {:+.3} g, at V_D {:+.3} / {:+.3} g",
                    d.weight_n,
                    d.wing_loading_pa,
                    d.v_s1_mps,
                    d.v_s_inv_mps,
                    d.v_a_mps,
                    d.v_c_mps,
                    d.v_d_mps,
                    d.gust_mass_ratio,
                    d.gust_alleviation_factor,
                    d.gust_n_at_vc.0,
                    d.gust_n_at_vc.1,
                    d.gust_n_at_vd.0,
                    d.gust_n_at_vd.1
                );
            }
            if let Some(p) = svg {
                let r = LoadReport::new(&l);
                std::fs::write(&p, morphwing_loads::vn_plot_svg(&r)?)
                    .with_context(|| format!("cannot write {}", p.display()))?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Cmd::Limits { check } => {
            match check {
                None => print!("{}", Limits::shipped_yaml()),
                Some(p) => {
                    let l = Limits::from_yaml_file(&p)?;
                    println!("{}: valid", p.display());
                    print!("{}", l.to_yaml()?);
                }
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

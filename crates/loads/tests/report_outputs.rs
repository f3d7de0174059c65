//! The report's JSON, markdown and SVG, and its bounded memory on a long record.

use morphwing_loads::{EventKind, Limits, LoadAnalysis, LoadSample, analyze};

fn sample(t_s: f64, n: f64, v: f64) -> LoadSample {
    LoadSample {
        t_s,
        n_z_raw: n,
        airspeed_mps: Some(v),
    }
}

fn short_report() -> morphwing_loads::LoadReport {
    let ns = [1.0, 2.0, 2.6, 3.0, 2.4, 1.0, 0.0, -1.3, -0.2, 1.0];
    analyze(
        Limits::paper(),
        ns.iter()
            .enumerate()
            .map(|(i, n)| sample(100.0 + i as f64 * 0.25, *n, 15.0 + i as f64)),
    )
    .unwrap()
}

#[test]
fn json_has_the_issue_6_fields() {
    let r = short_report();
    let v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
    for k in [
        "samples",
        "duration_s",
        "n_max",
        "n_min",
        "t_n_max_s",
        "t_n_min_s",
        "limits",
        "events",
        "min_margin_of_safety",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    assert_eq!(v["samples"], 10);
    assert_eq!(v["duration_s"], 2.25);
    assert_eq!(v["n_max"], 3.0);
    assert_eq!(v["t_n_max_s"], 100.75);
    assert_eq!(v["n_min"], -1.3);
    assert_eq!(v["t_n_min_s"], 101.75);
    assert_eq!(v["limits"]["load_factor"]["limit_positive_g"], 2.5);
    assert_eq!(v["limits"]["monitor"]["filter"], "none");
    let events = v["events"].as_array().unwrap();
    assert_eq!(events.len(), 4);
    let lim = events
        .iter()
        .find(|e| e["kind"] == "LIMIT_EXCEEDED" && e["limit_g"] == 2.5)
        .unwrap();
    assert_eq!(lim["start_s"], 100.5);
    assert_eq!(lim["end_s"], 101.0);
    assert_eq!(lim["peak_n_z"], 3.0);
    assert_eq!(lim["in_progress"], false);
    assert_eq!(v["counts_by_status"]["LIMIT_EXCEEDED"], 3);
    assert!(v["min_margin_of_safety"].as_f64().unwrap() < 0.0);
    // At 3.0 g: load 2.5 / 3 - 1 = -0.1667 governs (skin 2 / (3 x 1.47 / 1.9) - 1 = -0.1383).
    assert_eq!(v["min_margin_component"], "load");
    // The JSON reads back into the summary (the offline tool can compare live and offline).
    let back: morphwing_loads::ReportSummary = serde_json::from_value(v).unwrap();
    assert_eq!(back, r.summary());
}

#[test]
fn empty_report_is_valid_json_with_nulls() {
    let r = analyze(Limits::paper(), std::iter::empty()).unwrap();
    let v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
    assert_eq!(v["samples"], 0);
    assert!(v["n_max"].is_null() && v["min_margin_of_safety"].is_null());
    assert!(
        morphwing_loads::time_plot_svg(&r)
            .unwrap()
            .contains("no samples")
    );
    assert!(morphwing_loads::vn_plot_svg(&r).unwrap().contains("</svg>"));
}

#[test]
fn markdown_lists_figures_events_and_assumptions() {
    let md = short_report().to_markdown(Some("load_factor.svg"), Some("vn_diagram.svg"));
    assert!(md.starts_with("## Structural loads"));
    assert!(md.contains("| n_z max | 3.000 g at 100.750 s |"), "{md}");
    assert!(
        md.contains("| 2 | LIMIT_EXCEEDED | 100.500 | 101.000 | 0.500 | +3.000 |"),
        "{md}"
    );
    assert!(md.contains("n_ref = 1.9 g"));
    assert!(md.contains("![V-n diagram with the flight points](vn_diagram.svg)"));
}

#[test]
fn svg_plots_carry_limits_events_and_speeds() {
    let r = short_report();
    let t = morphwing_loads::time_plot_svg(&r).unwrap();
    assert!(t.starts_with("<svg") && t.trim_end().ends_with("</svg>"));
    for want in [
        "limit +2.50 / -1.00 g",
        "ultimate +3.75 / -1.50 g",
        "LIMIT_EXCEEDED episode",
        "LIMIT_EXCEEDED +3.00 g",
        "t - t0 [s]",
    ] {
        assert!(t.contains(want), "time plot lacks {want}");
    }
    let v = morphwing_loads::vn_plot_svg(&r).unwrap();
    for want in [
        "V_S1 10.0",
        "V_A 15.8",
        "V_C 21.2",
        "V_D 29.6",
        "gust lines",
        "flight points",
        "beyond a limit or outside the envelope",
    ] {
        assert!(v.contains(want), "V-n plot lacks {want}");
    }
    // Every sample here has an airspeed; all 10 are kept as flight points (each its own bucket).
    assert_eq!(r.series().flight_points().len(), 10);
    assert!(v.matches("<circle").count() >= 10);
}

#[test]
fn write_files_writes_the_four_files() {
    let dir = std::env::temp_dir().join(format!("mw-loads-report-{}", std::process::id()));
    let files = short_report().write_files(&dir).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "report.json",
            "report.md",
            "load_factor.svg",
            "vn_diagram.svg"
        ]
    );
    for f in &files {
        assert!(std::fs::metadata(f).unwrap().len() > 100);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Two million samples (a 200 Hz IMU for 2.8 hours) with one 5.2 g spike and one -2 g dip:
/// the plot series stays within its bucket budget and both extremes survive the decimation.
#[test]
fn long_record_memory_is_bounded_and_peaks_survive() {
    let limits = Limits::paper();
    let buckets = limits.report.plot_buckets;
    let mut a = LoadAnalysis::new(limits);
    let n = 2_000_000u64;
    let spike = 1_234_567u64;
    let dip = 345_678u64;
    for i in 0..n {
        let t = i as f64 * 0.005;
        let v = if i == spike {
            5.2
        } else if i == dip {
            -2.0
        } else {
            1.0 + 0.3 * (t * 0.7).sin()
        };
        a.push(sample(t, v, 18.0)).unwrap();
    }
    a.finish(n as f64 * 0.005);
    let r = a.into_report();
    let trace: Vec<(f64, f64)> = r.series().trace(10.0).into_iter().flatten().collect();
    assert!(trace.len() <= 2 * buckets, "{} points", trace.len());
    assert!(trace.len() > buckets / 2);
    assert!(trace.contains(&(spike as f64 * 0.005, 5.2)));
    assert!(trace.contains(&(dip as f64 * 0.005, -2.0)));
    let pts = r.series().flight_points();
    assert!(pts.len() <= 3 * buckets);
    assert!(
        pts.iter()
            .any(|p| p.n_z == 5.2 && p.status >= morphwing_loads::Status::UltimateExceeded)
    );
    let s = r.summary();
    assert_eq!(s.samples, n);
    assert_eq!(s.n_max, Some(5.2));
    assert_eq!(s.events_by_kind[EventKind::UltimateExceeded.name()], 2);
}

#[test]
fn event_list_is_bounded_but_all_are_counted() {
    let mut l = Limits::paper();
    l.report.max_events = 5;
    let r = analyze(
        l,
        (0..100).map(|i| sample(i as f64 * 0.125, if i % 2 == 0 { 2.7 } else { 1.0 }, 15.0)),
    )
    .unwrap();
    let s = r.summary();
    assert_eq!(s.events.len(), 5);
    // 50 spikes, each a WARNING and a LIMIT_EXCEEDED episode.
    assert_eq!(
        s.events_by_kind["LIMIT_EXCEEDED"] + s.events_by_kind["WARNING"],
        100
    );
    assert_eq!(s.events_dropped, 95);
}

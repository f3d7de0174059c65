//! `run_deploy`: the JSON object exactly as the issue spells it, the table, CSV, SVG, and
//! errors that name the file, line and field.

use std::path::PathBuf;

use morphwing_wing::cli::{DeployArgs, run_deploy};
use morphwing_wing::{Model, SimOptions, WingParams, simulate};

fn args(model: Model, units: usize) -> DeployArgs {
    DeployArgs {
        units,
        model,
        config: None,
        no_lock: false,
        json: true,
        plot: None,
        csv: None,
    }
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("morphwing-wing-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn run(a: &DeployArgs) -> Result<String, String> {
    let mut out = Vec::new();
    match run_deploy(a, &mut out) {
        Ok(()) => Ok(String::from_utf8(out).unwrap()),
        Err(e) => Err(e.to_string()),
    }
}

#[test]
fn json_has_exactly_the_issue_fields_in_order() {
    let text = run(&args(Model::Coupled, 5)).unwrap();
    assert_eq!(text.lines().count(), 1);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let obj = v.as_object().unwrap();
    let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "fully_deployed_time_s",
            "model",
            "span_deployed_m",
            "span_folded_m",
            "units"
        ]
    );
    // order as spelled in the issue
    let pos = |k: &str| text.find(&format!("\"{k}\"")).unwrap();
    assert!(pos("model") < pos("units") && pos("units") < pos("fully_deployed_time_s"));
    assert!(
        pos("fully_deployed_time_s") < pos("span_folded_m")
            && pos("span_folded_m") < pos("span_deployed_m")
    );
    assert_eq!(v["model"], "coupled");
    let units = v["units"].as_array().unwrap();
    assert_eq!(units.len(), 5);
    for (i, u) in units.iter().enumerate() {
        let mut k: Vec<&str> = u.as_object().unwrap().keys().map(String::as_str).collect();
        k.sort();
        assert_eq!(
            k,
            [
                "index",
                "lock_kinetic_energy_j",
                "lock_state",
                "lock_time_s"
            ]
        );
        assert_eq!(u["index"], i + 1);
        assert_eq!(u["lock_state"], "LOCKED");
        assert!(u["lock_time_s"].as_f64().unwrap() > 0.0);
        assert!(u["lock_kinetic_energy_j"].as_f64().unwrap() >= 1.7e-3);
    }
    // tip (index 5) first, root (index 1) last
    assert!(units[4]["lock_time_s"].as_f64() < units[0]["lock_time_s"].as_f64());
    let fully = v["fully_deployed_time_s"].as_f64().unwrap();
    assert_eq!(fully, units[0]["lock_time_s"].as_f64().unwrap());
    assert!((v["span_deployed_m"].as_f64().unwrap() - 2.0).abs() < 1e-12);
    assert!((v["span_folded_m"].as_f64().unwrap() - 1.22).abs() < 1e-12);
    // and the same numbers as the library
    let d = simulate(
        &WingParams::default(),
        Model::Coupled,
        5,
        SimOptions::default(),
    )
    .unwrap();
    for (u, r) in units.iter().zip(&d.units) {
        assert_eq!(u["lock_time_s"].as_f64(), r.lock_time_s);
    }
}

#[test]
fn no_lock_json_reports_first_equilibrium_times() {
    let mut a = args(Model::PaperChain, 2);
    a.no_lock = true;
    let v: serde_json::Value = serde_json::from_str(&run(&a).unwrap()).unwrap();
    let u = v["units"].as_array().unwrap();
    assert_eq!(u[0]["lock_state"], "UNLOCKED");
    assert!((u[0]["lock_time_s"].as_f64().unwrap() - 0.26404).abs() < 1e-5);
    assert!((u[1]["lock_time_s"].as_f64().unwrap() - 0.19075).abs() < 1e-5);
    assert_eq!(v["model"], "paper-chain");
}

#[test]
fn table_output() {
    let mut a = args(Model::Nonlinear, 3);
    a.json = false;
    let t = run(&a).unwrap();
    assert!(t.contains("model nonlinear, 3 units, locks on"), "{t}");
    assert!(
        t.contains("1 root") && t.contains("3 tip") && t.contains("LOCKED"),
        "{t}"
    );
    assert!(t.contains("fully deployed after"), "{t}");
}

#[test]
fn csv_time_series() {
    let path = scratch("series.csv");
    let mut a = args(Model::PaperChain, 3);
    a.csv = Some(path.clone());
    run(&a).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 6 + 3 * 5);
    assert_eq!(
        &header[..6],
        [
            "t_s",
            "phase",
            "morphing_segment_length_m",
            "semi_span_m",
            "span_ratio",
            "extension_fraction"
        ]
    );
    assert_eq!(
        &header[6..11],
        [
            "theta_1_rad",
            "theta_rate_1_rad_s",
            "rib_spacing_1_m",
            "lock_state_1",
            "x_1_m"
        ]
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let d = simulate(
        &WingParams::default(),
        Model::PaperChain,
        3,
        SimOptions::default(),
    )
    .unwrap();
    assert_eq!(rows.len(), d.output_times().len());
    assert!(rows.iter().all(|r| r.len() == header.len()));
    // the row at the tip's lock time is LOCKED for the tip and shows theta = 0
    let t_tip = d.units[2].lock_time_s.unwrap();
    let row = rows
        .iter()
        .find(|r| r[0].parse::<f64>().unwrap() == t_tip)
        .expect("event row");
    assert_eq!(row[6 + 2 * 5 + 3], "LOCK_FAILED"); // paper-chain tip: below 1.7 mJ
    assert_eq!(row[6 + 2 * 5].parse::<f64>().unwrap(), 0.0);
    assert_eq!(rows.last().unwrap()[1], "FAULT");
    assert_eq!(rows[0][1], "DEPLOYING");
    // times increase
    let ts: Vec<f64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert!(ts.windows(2).all(|w| w[1] > w[0]));
}

#[test]
fn svg_plot_has_a_line_per_unit_and_lock_marks() {
    let path = scratch("plot.svg");
    let mut a = args(Model::Coupled, 4);
    a.plot = Some(path.clone());
    run(&a).unwrap();
    let svg = std::fs::read_to_string(&path).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..80.min(svg.len())]);
    assert!(svg.trim_end().ends_with("</svg>"));
    // one data line and one legend swatch per unit (width 2), one lock marker line per unit
    assert_eq!(
        svg.matches("stroke-width=\"2\"").count(),
        2 * 4,
        "unit lines"
    );
    assert_eq!(
        svg.matches("opacity=\"0.35\"").count(),
        4,
        "lock instant lines"
    );
    assert!(svg.contains("rod angle theta [deg]"));
    assert!(svg.contains("unit 1 (root)") && svg.contains("unit 4 (tip)"));
    assert_eq!(svg.matches("<circle").count(), 4);
}

#[test]
fn config_errors_name_file_line_and_field() {
    let path = scratch("bad.yaml");
    std::fs::write(
        &path,
        "unit:\n  rod_mass_kg: 0.002\n  spring:\n    wire_diameter_m: -0.0003\n",
    )
    .unwrap();
    let mut a = args(Model::Coupled, 2);
    a.config = Some(path.clone());
    let e = run(&a).unwrap_err();
    assert!(e.contains(&format!("{}:4", path.display())), "{e}");
    assert!(e.contains("unit.spring.wire_diameter_m"), "{e}");
    std::fs::write(&path, "unit:\n  rod_mass_kg: [1, 2]\n").unwrap();
    let e = run(&a).unwrap_err();
    assert!(
        e.contains(&format!("{}:2", path.display())) && e.contains("unit.rod_mass_kg"),
        "{e}"
    );
    std::fs::write(&path, "unit:\n  rod_mass_kg: 0.002\n  - x\n").unwrap();
    let e = run(&a).unwrap_err();
    assert!(
        e.contains(&format!("{}:3:3", path.display())) && e.contains("field `unit`"),
        "{e}"
    );
    assert!(!e.contains("at line"), "location given once: {e}");
    std::fs::write(&path, "unit:\n  rod_mass_kg: 0.002\n  rod_mas_kg: 0.002\n").unwrap();
    let e = run(&a).unwrap_err();
    assert!(
        e.contains(&format!("{}:3", path.display())) && e.contains("rod_mas_kg"),
        "{e}"
    );
    a.config = Some(scratch("missing.yaml"));
    let e = run(&a).unwrap_err();
    assert!(
        e.contains("missing.yaml") && e.contains("cannot read"),
        "{e}"
    );
    // a valid partial file is used
    std::fs::write(&path, "lock:\n  energy_absorption_j: 1.0\n").unwrap();
    a.config = Some(path);
    let v: serde_json::Value = serde_json::from_str(&run(&a).unwrap()).unwrap();
    assert_eq!(v["units"][0]["lock_state"], "LOCK_FAILED");
}

#[test]
fn zero_units_rejected() {
    let e = run(&args(Model::Nonlinear, 0)).unwrap_err();
    assert!(e.contains("--units") && e.contains("at least 1"), "{e}");
}

#[test]
fn failed_plot_keeps_the_json_already_printed() {
    let mut a = args(Model::Nonlinear, 1);
    a.plot = Some(PathBuf::from("/nonexistent-dir-for-test/plot.svg"));
    let mut out = Vec::new();
    let e = run_deploy(&a, &mut out).unwrap_err().to_string();
    assert!(e.contains("/nonexistent-dir-for-test"), "{e}");
    let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
    assert_eq!(v["model"], "nonlinear");
}

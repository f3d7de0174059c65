//! Outputs of a deployment: the JSON summary, the CSV time series and the SVG plot.

use std::io::Write;
use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use crate::error::WingError;
use crate::model::Model;
use crate::sim::{Deployment, EventKind, LockState};

/// One unit in the JSON summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JsonUnit {
    /// 1 = root unit, n = tip unit.
    pub index: usize,
    /// Lock time (with --no-lock: first equilibrium time) after release, s; null if never.
    pub lock_time_s: Option<f64>,
    /// `LOCKED`, `LOCK_FAILED` or `UNLOCKED`.
    pub lock_state: LockState,
    /// Kinetic energy taken out by the lock at that instant, J; null if never reached.
    pub lock_kinetic_energy_j: Option<f64>,
}

/// The JSON summary printed by `morphwing sim deploy --json`, fields in the order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JsonSummary {
    /// `paper-chain`, `nonlinear` or `coupled`.
    pub model: Model,
    /// Per unit, root first.
    pub units: Vec<JsonUnit>,
    /// Time after release at which the last unit locked (reached equilibrium), s; null if some
    /// unit never did.
    pub fully_deployed_time_s: Option<f64>,
    /// Span tip to tip (both wings) fully folded, m.
    pub span_folded_m: f64,
    /// Span tip to tip (both wings) fully deployed, m.
    pub span_deployed_m: f64,
}

impl JsonSummary {
    /// The summary of a deployment.
    pub fn new(d: &Deployment) -> Self {
        JsonSummary {
            model: d.model,
            units: d
                .units
                .iter()
                .map(|u| JsonUnit {
                    index: u.index,
                    lock_time_s: u.lock_time_s,
                    lock_state: u.lock_state,
                    lock_kinetic_energy_j: u.lock_kinetic_energy_j,
                })
                .collect(),
            fully_deployed_time_s: d.fully_deployed_time_s,
            span_folded_m: d.span.span_folded_m(),
            span_deployed_m: d.span.span_deployed_m(),
        }
    }
}

/// Writes the JSON summary (one object, one line) followed by a newline.
pub fn write_json(d: &Deployment, out: &mut dyn Write) -> Result<(), WingError> {
    let err = |e: String| WingError::Output {
        target: "stdout".into(),
        message: e,
    };
    serde_json::to_writer(&mut *out, &JsonSummary::new(d)).map_err(|e| err(e.to_string()))?;
    writeln!(out).map_err(|e| err(e.to_string()))
}

/// Writes a human-readable table of the results.
pub fn write_table(d: &Deployment, out: &mut dyn Write) -> Result<(), WingError> {
    let io = |e: std::io::Error| WingError::Output {
        target: "stdout".into(),
        message: e.to_string(),
    };
    let n = d.n_units();
    let what = if d.lock_enabled {
        "lock"
    } else {
        "first equilibrium"
    };
    writeln!(
        out,
        "model {}, {} unit{}, locks {} (snap-fit energy absorption {:.3} mJ)",
        d.model,
        n,
        if n == 1 { "" } else { "s" },
        if d.lock_enabled { "on" } else { "off" },
        d.units
            .first()
            .map(|u| u.snap_fit_energy_j * 1e3)
            .unwrap_or(0.0)
    )
    .map_err(io)?;
    writeln!(
        out,
        "{:>6}  {:>16}  {:>12}  {:>16}",
        "unit",
        format!("{what} [s]"),
        "state",
        "lock KE [mJ]"
    )
    .map_err(io)?;
    for u in &d.units {
        let label = if u.index == 1 && n > 1 {
            format!("{} root", u.index)
        } else if u.index == n && n > 1 {
            format!("{} tip", u.index)
        } else {
            u.index.to_string()
        };
        let t = u
            .lock_time_s
            .map(|t| format!("{t:.6}"))
            .unwrap_or_else(|| "never".into());
        let e = u
            .lock_kinetic_energy_j
            .map(|e| format!("{:.4}", e * 1e3))
            .unwrap_or_else(|| "-".into());
        writeln!(
            out,
            "{label:>6}  {t:>16}  {:>12}  {e:>16}",
            u.lock_state.as_str()
        )
        .map_err(io)?;
    }
    match d.fully_deployed_time_s {
        Some(t) => writeln!(out, "fully deployed after {t:.6} s").map_err(io)?,
        None => writeln!(out, "not fully deployed within {:.3} s", d.end_time_s()).map_err(io)?,
    }
    writeln!(
        out,
        "span {:.4} m folded -> {:.4} m deployed (semi-span {:.4} -> {:.4} m, ratio {:.4})",
        d.span.span_folded_m(),
        d.span.span_deployed_m(),
        d.span.folded_semi_span_m(),
        d.span.deployed_semi_span_m(),
        d.span.span_ratio(d.span.deployed_semi_span_m())
    )
    .map_err(io)?;
    Ok(())
}

/// Writes the time series as CSV: one row per output time (see
/// [`Deployment::output_times`]). Columns: `t_s, phase, morphing_segment_length_m, semi_span_m,
/// span_ratio, extension_fraction`, then per unit i (1 = root) `theta_i_rad,
/// theta_rate_i_rad_s, rib_spacing_i_m, lock_state_i` and, for `paper-chain`, `x_i_m`.
pub fn write_csv(d: &Deployment, out: &mut dyn Write) -> Result<(), WingError> {
    let io = |e: std::io::Error| WingError::Output {
        target: "CSV".into(),
        message: e.to_string(),
    };
    let n = d.n_units();
    let chain = d.model == Model::PaperChain;
    let mut header = String::from(
        "t_s,phase,morphing_segment_length_m,semi_span_m,span_ratio,extension_fraction",
    );
    for i in 1..=n {
        header.push_str(&format!(
            ",theta_{i}_rad,theta_rate_{i}_rad_s,rib_spacing_{i}_m,lock_state_{i}"
        ));
        if chain {
            header.push_str(&format!(",x_{i}_m"));
        }
    }
    writeln!(out, "{header}").map_err(io)?;
    let mut snap = d.sample(0.0);
    let mut line = String::new();
    for t in d.output_times() {
        d.sample_into(t, &mut snap);
        line.clear();
        line.push_str(&format!(
            "{},{},{},{},{},{}",
            t,
            snap.phase.as_str(),
            snap.morphing_segment_length_m,
            snap.semi_span_m,
            snap.span_ratio,
            snap.extension_fraction
        ));
        for u in &snap.units {
            line.push_str(&format!(
                ",{},{},{},{}",
                u.theta_rad,
                u.theta_rate_rad_s,
                u.rib_spacing_m,
                u.lock_state.as_str()
            ));
            if let Some(x) = u.displacement_m {
                line.push_str(&format!(",{x}"));
            }
        }
        writeln!(out, "{line}").map_err(io)?;
    }
    Ok(())
}

/// Writes the CSV time series to a file.
pub fn write_csv_file(d: &Deployment, path: &Path) -> Result<(), WingError> {
    let file = std::fs::File::create(path).map_err(|source| WingError::Io {
        path: path.to_path_buf(),
        action: "cannot create CSV file",
        source,
    })?;
    let mut w = std::io::BufWriter::new(file);
    write_csv(d, &mut w).map_err(|e| match e {
        WingError::Output { message, .. } => WingError::Output {
            target: path.display().to_string(),
            message,
        },
        other => other,
    })?;
    w.flush().map_err(|source| WingError::Io {
        path: path.to_path_buf(),
        action: "cannot write CSV file",
        source,
    })
}

/// Draws angle (or, for `paper-chain`, displacement) against time for every unit, with the
/// lock (or first-equilibrium) instants marked, like the paper's Figures 16-22; SVG.
pub fn write_svg(d: &Deployment, path: &Path) -> Result<(), WingError> {
    let target = path.display().to_string();
    let perr = |e: String| WingError::Output {
        target: target.clone(),
        message: e,
    };
    // plotters reports a missing directory only when it presents; check first for a clear error
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty())
        && !parent.is_dir()
    {
        return Err(perr(format!(
            "directory {} does not exist",
            parent.display()
        )));
    }
    let chain = d.model == Model::PaperChain;
    let n = d.n_units();
    let times = d.output_times();
    let t_end = times.last().copied().unwrap_or(1.0).max(1e-6);
    // series per unit
    let mut series: Vec<Vec<(f64, f64)>> = vec![Vec::with_capacity(times.len()); n];
    let mut snap = d.sample(0.0);
    for &t in &times {
        d.sample_into(t, &mut snap);
        for (i, u) in snap.units.iter().enumerate() {
            let y = if chain {
                u.displacement_m.unwrap_or(0.0) * 1e3
            } else {
                u.theta_rad.to_degrees()
            };
            series[i].push((t, y));
        }
    }
    let (mut y_min, mut y_max) = series
        .iter()
        .flatten()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, y)| {
            (a.min(y), b.max(y))
        });
    if !y_min.is_finite() || !y_max.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    let pad = 0.05 * (y_max - y_min).max(1e-9);
    let (y_lo, y_hi) = (y_min - pad, y_max + pad);
    let root = SVGBackend::new(path, (1000, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| perr(e.to_string()))?;
    let title = format!(
        "{}: {} unit{}, {}",
        d.model,
        n,
        if n == 1 { "" } else { "s" },
        if d.lock_enabled {
            "locks on"
        } else {
            "no locks (free system)"
        }
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_end, y_lo..y_hi)
        .map_err(|e| perr(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc("time since release t [s]")
        .y_desc(if chain {
            "displacement x [mm]"
        } else {
            "rod angle theta [deg]"
        })
        .draw()
        .map_err(|e| perr(e.to_string()))?;
    for (i, pts) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let label = if i == 0 && n > 1 {
            format!("unit {} (root)", i + 1)
        } else if i + 1 == n && n > 1 {
            format!("unit {} (tip)", i + 1)
        } else {
            format!("unit {}", i + 1)
        };
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
            .map_err(|e| perr(e.to_string()))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    // lock / equilibrium instants
    let marks: Vec<(usize, f64, EventKind)> = d
        .events
        .iter()
        .filter(|e| {
            matches!(
                e.kind,
                EventKind::Locked | EventKind::LockFailed | EventKind::Equilibrium
            )
        })
        .map(|e| (e.unit - 1, e.t_s, e.kind))
        .collect();
    for (i, t, kind) in marks {
        let color = Palette99::pick(i).to_rgba();
        let y = if chain { 0.0 } else { 0.0_f64.to_degrees() };
        let text = match kind {
            EventKind::Locked => format!("{t:.4} s"),
            EventKind::LockFailed => format!("{t:.4} s FAILED"),
            _ => format!("{t:.4} s"),
        };
        chart
            .draw_series(std::iter::once(Circle::new((t, y), 5, color.filled())))
            .map_err(|e| perr(e.to_string()))?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(t, y_lo), (t, y_hi)],
                color.mix(0.35).stroke_width(1),
            )))
            .map_err(|e| perr(e.to_string()))?;
        let dy = (y_hi - y_lo) * (0.05 + 0.045 * i as f64);
        chart
            .draw_series(std::iter::once(Text::new(
                text,
                (t, y + dy),
                ("sans-serif", 13).into_font().color(&color),
            )))
            .map_err(|e| perr(e.to_string()))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| perr(e.to_string()))?;
    root.present().map_err(|e| perr(e.to_string()))?;
    Ok(())
}

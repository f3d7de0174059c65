//! SVG plots of a [`LoadReport`]: n_z against time with the limit, ultimate and warning lines
//! and the episodes shaded; and the V-n diagram with the flight points.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::limits::Status;
use crate::monitor::EventKind;
use crate::report::{LoadReport, PlotPoint};

/// Width and height of the plots \[px\].
pub const PLOT_SIZE: (u32, u32) = (1200, 650);
/// Episodes drawn on the time plot (the report lists them all): keeps the SVG small.
const MAX_DRAWN_EVENTS: usize = 500;
/// Episodes whose peak is labelled with its value.
const MAX_LABELLED_EVENTS: usize = 40;

type DrawResult<T> = std::result::Result<T, String>;

fn es<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn kind_colour(k: EventKind) -> RGBColor {
    match k {
        EventKind::Warning => RGBColor(230, 150, 0),
        EventKind::LimitExceeded => RGBColor(220, 30, 30),
        EventKind::UltimateExceeded => RGBColor(120, 0, 0),
        EventKind::Critical => RGBColor(140, 0, 200),
    }
}

const LIMIT: RGBColor = RGBColor(220, 30, 30);
const ULTIMATE: RGBColor = RGBColor(120, 0, 0);
const WARN: RGBColor = RGBColor(230, 150, 0);
const TRACE: RGBColor = RGBColor(20, 80, 200);
const GUST: RGBColor = RGBColor(90, 120, 140);
const GREY: RGBColor = RGBColor(150, 150, 150);
const ENVELOPE: RGBColor = RGBColor(20, 140, 60);

/// The n_z-against-time plot as an SVG document.
///
/// # Errors
/// [`Error::Plot`] if the drawing back-end fails.
pub fn time_plot_svg(r: &LoadReport) -> Result<String> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, PLOT_SIZE).into_drawing_area();
        draw_time(r, &root).map_err(|message| Error::Plot {
            what: "load factor against time".into(),
            message,
        })?;
    }
    Ok(buf)
}

/// The V-n diagram with the flight points as an SVG document.
///
/// # Errors
/// [`Error::Plot`] if the drawing back-end fails.
pub fn vn_plot_svg(r: &LoadReport) -> Result<String> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, PLOT_SIZE).into_drawing_area();
        draw_vn(r, &root).map_err(|message| Error::Plot {
            what: "V-n diagram".into(),
            message,
        })?;
    }
    Ok(buf)
}

fn hline<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    x: (f64, f64),
    y: f64,
    colour: RGBColor,
    dashed: bool,
    label: String,
) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    let style = ShapeStyle::from(colour).stroke_width(if dashed { 1 } else { 2 });
    let pts = vec![(x.0, y), (x.1, y)];
    let anno = if dashed {
        chart
            .draw_series(DashedLineSeries::new(pts, 8, 5, style))
            .map_err(es)?
    } else {
        chart.draw_series(LineSeries::new(pts, style)).map_err(es)?
    };
    if !label.is_empty() {
        anno.label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
    }
    Ok(())
}

fn draw_time<DB: DrawingBackend>(r: &LoadReport, root: &DrawingArea<DB, Shift>) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(es)?;
    let s = r.summary();
    let l = r.limits();
    let t0 = s.t_start_s.unwrap_or(0.0);
    let span = s.duration_s.max(1e-3);
    let lo = s.n_min.unwrap_or(0.0).min(l.ultimate_negative_g()) - 0.5;
    let hi = s.n_max.unwrap_or(1.0).max(l.ultimate_positive_g()) + 0.5;
    let caption = if s.samples == 0 {
        "Load factor n_z: no samples".to_string()
    } else {
        format!(
            "Load factor n_z ({} samples, filter {}), t0 = {:.3} s",
            s.samples, s.filter, t0
        )
    };
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..span, lo..hi)
        .map_err(es)?;
    chart
        .configure_mesh()
        .x_desc("t - t0 [s]")
        .y_desc("n_z [g]")
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(es)?;

    // Episodes, shaded from start to end (at least a hairline), strongest last.
    let min_w = span * 1e-3;
    let mut evs: Vec<_> = s.events.iter().take(MAX_DRAWN_EVENTS).collect();
    evs.sort_by_key(|e| e.kind);
    let mut seen = [false; 4];
    for e in &evs {
        let c = kind_colour(e.kind);
        let x0 = e.start_s - t0;
        let x1 = (e.end_s - t0).max(x0 + min_w);
        let anno = chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x0, hi), (x1, lo)],
                c.mix(0.18).filled(),
            )))
            .map_err(es)?;
        let k = e.kind as usize - 1;
        if !seen[k] {
            seen[k] = true;
            anno.label(format!("{} episode", e.kind.name()))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.mix(0.4).filled())
                });
        }
    }

    let x = (0.0, span);
    hline(
        &mut chart,
        x,
        l.warning_positive_g(),
        WARN,
        true,
        format!(
            "warning {:+.2} / {:+.2} g",
            l.warning_positive_g(),
            l.warning_negative_g()
        ),
    )?;
    hline(
        &mut chart,
        x,
        l.warning_negative_g(),
        WARN,
        true,
        String::new(),
    )?;
    hline(
        &mut chart,
        x,
        l.load_factor.limit_positive_g,
        LIMIT,
        false,
        format!(
            "limit {:+.2} / {:+.2} g",
            l.load_factor.limit_positive_g, l.load_factor.limit_negative_g
        ),
    )?;
    hline(
        &mut chart,
        x,
        l.load_factor.limit_negative_g,
        LIMIT,
        false,
        String::new(),
    )?;
    hline(
        &mut chart,
        x,
        l.ultimate_positive_g(),
        ULTIMATE,
        true,
        format!(
            "ultimate {:+.2} / {:+.2} g",
            l.ultimate_positive_g(),
            l.ultimate_negative_g()
        ),
    )?;
    hline(
        &mut chart,
        x,
        l.ultimate_negative_g(),
        ULTIMATE,
        true,
        String::new(),
    )?;

    // The n_z trace (min/max decimated), broken at gaps.
    let gap = (2.0 * r.series().bucket_width_s()).max(l.monitor.filter_max_gap_s);
    for (i, run) in r.series().trace(gap).into_iter().enumerate() {
        let pts: Vec<(f64, f64)> = run.into_iter().map(|(t, n)| (t - t0, n)).collect();
        let style = ShapeStyle::from(TRACE).stroke_width(1);
        if pts.len() == 1 {
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 2, TRACE.filled())))
                .map_err(es)?;
            continue;
        }
        let anno = chart.draw_series(LineSeries::new(pts, style)).map_err(es)?;
        if i == 0 {
            anno.label("n_z")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
    }

    // Peaks of the episodes.
    for e in s
        .events
        .iter()
        .filter(|e| e.kind != EventKind::Warning)
        .take(MAX_LABELLED_EVENTS)
    {
        let p = (e.peak_time_s - t0, e.peak_n_z);
        let c = kind_colour(e.kind);
        chart
            .draw_series(std::iter::once(Cross::new(p, 5, c.stroke_width(2))))
            .map_err(es)?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{} {:+.2} g", e.kind.name(), e.peak_n_z),
                p,
                ("sans-serif", 13).into_font().color(&c),
            )))
            .map_err(es)?;
    }

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(es)?;
    root.present().map_err(es)?;
    Ok(())
}

fn draw_vn<DB: DrawingBackend>(r: &LoadReport, root: &DrawingArea<DB, Shift>) -> DrawResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(es)?;
    let l = r.limits();
    let d = r.vn();
    let points = r.series().flight_points();
    let v_max = points
        .iter()
        .filter_map(|p| p.airspeed_mps)
        .fold(0.0f64, f64::max);
    let x_max = (d.v_d_mps * 1.15).max(v_max * 1.05);
    let (n_lo, n_hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(p.n_z), a.1.max(p.n_z))
        });
    let lo = [
        d.gust_n_at_vc.1,
        d.gust_n_at_vd.1,
        l.ultimate_negative_g(),
        n_lo,
    ]
    .into_iter()
    .fold(f64::INFINITY, f64::min)
        - 0.5;
    let hi = [
        d.gust_n_at_vc.0,
        d.gust_n_at_vd.0,
        l.ultimate_positive_g(),
        n_hi,
    ]
    .into_iter()
    .fold(f64::NEG_INFINITY, f64::max)
        + 0.5;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "V-n diagram: m = {} kg, S = {} m^2, C_L {} / {}, {} flight points",
                l.aircraft.mass_kg,
                l.aircraft.wing_area_m2,
                l.aircraft.cl_max,
                l.aircraft.cl_min,
                points.len()
            ),
            ("sans-serif", 22),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, lo..hi)
        .map_err(es)?;
    chart
        .configure_mesh()
        .x_desc("equivalent airspeed [m/s]")
        .y_desc("n_z [g]")
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(es)?;

    // Manoeuvring envelope.
    let env = d.envelope_polyline(60);
    chart
        .draw_series(std::iter::once(Polygon::new(
            env.clone(),
            ENVELOPE.mix(0.12).filled(),
        )))
        .map_err(es)?;
    let mut closed = env;
    if let Some(first) = closed.first().copied() {
        closed.push(first);
    }
    let env_style = ShapeStyle::from(ENVELOPE).stroke_width(2);
    chart
        .draw_series(LineSeries::new(closed, env_style))
        .map_err(es)?
        .label(format!(
            "manoeuvring envelope {:+.1} / {:+.1} g",
            d.limit_positive_g, d.limit_negative_g
        ))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], env_style));

    // Stall lines continued beyond the envelope up to the ultimate load factors.
    let steps = 40;
    let v_ult_pos = (d.v_s1_mps * l.ultimate_positive_g().sqrt()).min(x_max);
    let stall_pos: Vec<(f64, f64)> = (0..=steps)
        .map(|i| {
            let v = d.v_a_mps + (v_ult_pos - d.v_a_mps) * f64::from(i) / f64::from(steps);
            (v, d.stall_n_positive(v))
        })
        .collect();
    let v_ult_neg = (d.v_s_inv_mps * (-l.ultimate_negative_g()).sqrt()).min(x_max);
    let stall_neg: Vec<(f64, f64)> = (0..=steps)
        .map(|i| {
            let v = d.v_g_mps + (v_ult_neg - d.v_g_mps) * f64::from(i) / f64::from(steps);
            (v, d.stall_n_negative(v))
        })
        .collect();
    let grey = ShapeStyle::from(GREY).stroke_width(1);
    chart
        .draw_series(DashedLineSeries::new(stall_pos, 6, 4, grey))
        .map_err(es)?
        .label("stall lines (C_L max / min)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
    chart
        .draw_series(DashedLineSeries::new(stall_neg, 6, 4, grey))
        .map_err(es)?;

    // Ultimate envelope (limit x factor of safety).
    let ult = ShapeStyle::from(ULTIMATE).stroke_width(1);
    chart
        .draw_series(DashedLineSeries::new(
            vec![
                (v_ult_pos, l.ultimate_positive_g()),
                (d.v_d_mps, l.ultimate_positive_g()),
            ],
            8,
            5,
            ult,
        ))
        .map_err(es)?
        .label(format!(
            "ultimate {:+.2} / {:+.2} g",
            l.ultimate_positive_g(),
            l.ultimate_negative_g()
        ))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], ult));
    chart
        .draw_series(DashedLineSeries::new(
            vec![
                (v_ult_neg.min(d.v_c_mps), l.ultimate_negative_g()),
                (d.v_c_mps, l.ultimate_negative_g()),
                (d.v_d_mps, 0.0),
            ],
            8,
            5,
            ult,
        ))
        .map_err(es)?;

    // Gust lines (Pratt): from (0, 1) to V_C and V_D, and the gust envelope between them.
    let gust = ShapeStyle::from(GUST).stroke_width(1);
    let (c_up, c_dn) = d.gust_n_at_vc;
    let (d_up, d_dn) = d.gust_n_at_vd;
    let gust_lines = [
        [(0.0, 1.0), (d.v_c_mps, c_up)],
        [(0.0, 1.0), (d.v_c_mps, c_dn)],
        [(0.0, 1.0), (d.v_d_mps, d_up)],
        [(0.0, 1.0), (d.v_d_mps, d_dn)],
        [(d.v_c_mps, c_up), (d.v_d_mps, d_up)],
        [(d.v_c_mps, c_dn), (d.v_d_mps, d_dn)],
    ];
    for (i, g) in gust_lines.into_iter().enumerate() {
        let anno = chart
            .draw_series(DashedLineSeries::new(g, 4, 4, gust))
            .map_err(es)?;
        if i == 0 {
            anno.label(format!(
                "gust lines +/-{} m/s at V_C ({:+.2} / {:+.2} g), +/-{} m/s at V_D",
                d.gust_vc_mps, c_up, c_dn, d.gust_vd_mps
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], gust));
        }
    }

    // Characteristic speeds.
    let marks = [
        ("V_S1", d.v_s1_mps),
        ("V_A", d.v_a_mps),
        ("V_C", d.v_c_mps),
        ("V_D", d.v_d_mps),
    ];
    for (name, v) in marks {
        chart
            .draw_series(DashedLineSeries::new(
                vec![(v, lo), (v, hi)],
                3,
                5,
                ShapeStyle::from(RGBColor(190, 190, 190)),
            ))
            .map_err(es)?;
        chart
            .draw_series(std::iter::once(Text::new(
                format!("{name} {v:.1}"),
                (v, hi - 0.05 * (hi - lo)),
                ("sans-serif", 13),
            )))
            .map_err(es)?;
    }

    // Flight points: inside and within limits in blue, beyond a limit or outside in red.
    let (bad, good): (Vec<&PlotPoint>, Vec<&PlotPoint>) = points
        .iter()
        .partition(|p| p.outside_envelope || p.status >= Status::LimitExceeded);
    if !good.is_empty() {
        chart
            .draw_series(good.iter().filter_map(|p| {
                p.airspeed_mps
                    .map(|v| Circle::new((v, p.n_z), 2, TRACE.mix(0.7).filled()))
            }))
            .map_err(es)?
            .label("flight points")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, TRACE.filled()));
    }
    if !bad.is_empty() {
        chart
            .draw_series(bad.iter().filter_map(|p| {
                p.airspeed_mps
                    .map(|v| Circle::new((v, p.n_z), 3, LIMIT.filled()))
            }))
            .map_err(es)?
            .label("beyond a limit or outside the envelope")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, LIMIT.filled()));
    }

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(es)?;
    root.present().map_err(es)?;
    Ok(())
}

//! report.md (a flight-test engineer's report) and the short terminal summary.

use std::fmt::Write as _;

use morphwing_loads::LoadReport;

use crate::builder::{FlightReport, PlotLinks};
use crate::names::utc_iso;

fn f(v: Option<f64>, d: usize) -> String {
    v.filter(|v| v.is_finite())
        .map_or_else(|| "n/a".to_string(), |v| format!("{v:.d$}"))
}

/// Signed, `d` decimals; a value that rounds to zero is written `0.000` (no "-0.000" for a
/// margin of -1.6e-8 at a load factor flown exactly to the limit).
fn fs(v: Option<f64>, d: usize) -> String {
    v.filter(|v| v.is_finite()).map_or_else(
        || "n/a".to_string(),
        |v| {
            let t = format!("{v:+.d$}");
            if t[1..].chars().all(|c| c == '0' || c == '.') {
                t[1..].to_string()
            } else {
                t
            }
        },
    )
}

fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{:.3} %", v * 100.0)
    } else {
        "n/a".into()
    }
}

fn title(r: &FlightReport) -> String {
    let name = r
        .source
        .path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| r.source.path.display().to_string());
    format!("Flight-test report: {name}")
}

/// The margin of one kind (`load`, `skeleton`, `skin`) and its time.
fn margin(r: &FlightReport, kind: &str) -> String {
    match r.loads.min_margins.get(kind) {
        Some(m) => format!("{} at {:.3} s", fs(Some(m.value), 3), m.t_s),
        None => "n/a".into(),
    }
}

/// report.md.
pub fn render(r: &FlightReport, loads: &LoadReport, links: &PlotLinks) -> String {
    let mut md = String::new();
    let s = &r.loads;
    let _ = writeln!(md, "# {}\n", title(r));
    let src = &r.source;
    let _ = writeln!(
        md,
        "Input: `{}` ({}, {} file{}), {} messages over {:.3} s{}.\n",
        src.path.display(),
        src.kind,
        src.files.len(),
        if src.files.len() == 1 { "" } else { "s" },
        src.messages,
        src.duration_s,
        match (src.start_ns, src.end_ns) {
            (Some(a), Some(b)) => format!(
                ", {} to {}",
                utc_iso(a.min(i64::MAX as u64) as i64),
                utc_iso(b.min(i64::MAX as u64) as i64)
            ),
            _ => String::new(),
        }
    );
    if r.has_problems() {
        let _ = writeln!(
            md,
            "**The input is damaged or incomplete** ({} problem{}): this report covers every \
             valid message; see [Input problems](#input-problems).\n",
            src.problems.len() as u64 + src.problems_not_listed,
            if src.problems.len() as u64 + src.problems_not_listed == 1 {
                ""
            } else {
                "s"
            }
        );
    }
    if let Some(t0) = &r.t0_utc {
        let _ = writeln!(
            md,
            "Times of the loads are seconds after t0 = {t0} (the first IMU sample's stamp); \
             deployment times are seconds after the release.\n"
        );
    }

    // Summary.
    let _ = writeln!(md, "## Summary\n");
    let _ = writeln!(md, "| item | value |\n|---|---|");
    let th = &s.thresholds;
    let _ = writeln!(
        md,
        "| n_z max / limit | {} g at {} s / {:+.2} g |",
        fs(s.n_max, 3),
        f(s.t_n_max_s, 3),
        th.limit_positive_g
    );
    let _ = writeln!(
        md,
        "| n_z min / limit | {} g at {} s / {:+.2} g |",
        fs(s.n_min, 3),
        f(s.t_n_min_s, 3),
        th.limit_negative_g
    );
    let _ = writeln!(
        md,
        "| smallest margin of safety | {} ({}) at {} s |",
        fs(s.min_margin_of_safety, 3),
        s.min_margin_component
            .map_or("n/a".into(), |k| format!("{k:?}").to_lowercase()),
        f(s.t_min_margin_s, 3)
    );
    let _ = writeln!(
        md,
        "| margins: load / skeleton / skin | {} / {} / {} |",
        margin(r, "load"),
        margin(r, "skeleton"),
        margin(r, "skin")
    );
    let kinds: Vec<String> = s
        .events_by_kind
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    let _ = writeln!(md, "| load episodes | {} |", kinds.join(", "));
    if let Some(d) = &r.deployment {
        let locked = d.units.iter().filter(|u| u.lock_state == "LOCKED").count();
        let _ = writeln!(
            md,
            "| wing deployment | {}, {} of {} units locked, deployment time {} s |",
            d.phase,
            locked,
            d.unit_count,
            f(d.fully_deployed_time_s, 4)
        );
    } else {
        let _ = writeln!(md, "| wing deployment | no deployment data |");
    }
    if let Some(l) = &r.link {
        let _ = writeln!(
            md,
            "| link | {} frames, {} lost ({}), {} CRC errors, {} parse errors |",
            l.frames_received,
            l.frames_lost,
            pct(l.loss_fraction),
            l.crc_errors,
            l.parse_errors
        );
    }
    if let Some(v) = &r.vehicle {
        let _ = writeln!(
            md,
            "| vehicle | {} / {}, sysid {}, mode {} |",
            v.vehicle_type_name, v.autopilot_name, v.sysid, v.mode
        );
    }
    let _ = writeln!(md);

    // Deployment.
    let _ = writeln!(md, "## Wing deployment\n");
    match &r.deployment {
        None => {
            let _ = writeln!(
                md,
                "No `/wing/deployment_state` or `/wing/lock_status` in the input.\n"
            );
        }
        Some(d) => {
            let _ = writeln!(
                md,
                "Model {}, {} units, phase {}{}{}.\n",
                if d.model.is_empty() { "n/a" } else { &d.model },
                d.unit_count,
                d.phase,
                match d.release_time_ns {
                    Some(ns) => format!(", released at {}", utc_iso(ns)),
                    None => String::new(),
                },
                match d.release_time_rel_s {
                    Some(t) => format!(" (t = {t:.3} s)"),
                    None => String::new(),
                }
            );
            let _ = writeln!(
                md,
                "| unit | lock state | deployment (lock) time after release [s] | kinetic \
                 energy at lock [J] | snap-fit energy [J] |\n|---|---|---|---|---|"
            );
            for u in &d.units {
                let _ = writeln!(
                    md,
                    "| {}{} | {} | {} | {} | {} |",
                    u.index,
                    if u.index == 1 { " (root)" } else { "" },
                    if u.lock_state == "LOCKED" {
                        u.lock_state.clone()
                    } else {
                        format!("**{}**", u.lock_state)
                    },
                    f(u.lock_time_s, 4),
                    f(u.lock_kinetic_energy_j, 5),
                    f(u.snap_fit_energy_j, 5)
                );
            }
            let _ = writeln!(md);
            if let Some(t) = d.fully_deployed_time_s {
                let _ = writeln!(md, "All units locked {t:.4} s after release.\n");
            }
            if let (Some(span), Some(ratio)) = (d.final_semi_span_m, d.final_span_ratio) {
                let _ = writeln!(
                    md,
                    "Final semi-span {span:.3} m, span ratio {ratio:.3} (to the folded \
                     semi-span).\n"
                );
            }
            if d.other_releases > 0 {
                let _ = writeln!(
                    md,
                    "{} further release(s) seen after the first; only the first deployment is \
                     plotted.\n",
                    d.other_releases
                );
            }
            if let Some(p) = &links.deployment {
                let _ = writeln!(
                    md,
                    "![Deployment angles against time with the lock instants]({p})\n"
                );
            }
        }
    }

    // Loads (the loads library's section, with its events, margins, assumptions, plots).
    let lf = links.load_factor.as_deref();
    let vn = links.vn.as_deref();
    md.push_str(&loads.to_markdown(lf, vn));
    let c = &r.loads_counters;
    if c.imu_without_acceleration > 0 || c.samples_rejected > 0 || c.decode_errors > 0 {
        let _ = writeln!(
            md,
            "- IMU messages without acceleration (covariance[0] = -1) skipped: {}; samples \
             rejected (time going backwards, non-finite): {}; undecodable input messages: {}.",
            c.imu_without_acceleration, c.samples_rejected, c.decode_errors
        );
    }
    let _ = writeln!(md);

    // Vehicle and link.
    let _ = writeln!(md, "## Vehicle\n");
    match &r.vehicle {
        None => {
            let _ = writeln!(md, "No vehicle state in the input.\n");
        }
        Some(v) => {
            let _ = writeln!(
                md,
                "| type | autopilot | sysid/compid | mode | armed | connected | MAVLink |\n\
                 |---|---|---|---|---|---|---|"
            );
            let _ = writeln!(
                md,
                "| {} ({}) | {} ({}) | {}/{} | {} | {} | {} | {} |\n",
                v.vehicle_type_name,
                v.vehicle_type,
                v.autopilot_name,
                v.autopilot,
                v.sysid,
                v.compid,
                v.mode,
                v.armed,
                v.connected,
                v.mavlink_version
            );
        }
    }
    let _ = writeln!(md, "## Link health\n");
    match &r.link {
        None => {
            let _ = writeln!(md, "No link statistics in the input.\n");
        }
        Some(l) => {
            let _ = writeln!(
                md,
                "From the {} (`{}`), at the end of the data; loss is sequence-number loss per \
                 (sysid, compid).\n",
                l.source, l.url
            );
            let _ = writeln!(md, "| figure | value |\n|---|---|");
            let _ = writeln!(md, "| frames received | {} |", l.frames_received);
            let _ = writeln!(
                md,
                "| frames lost | {} ({}) |",
                l.frames_lost,
                pct(l.loss_fraction)
            );
            let _ = writeln!(md, "| CRC errors | {} |", l.crc_errors);
            let _ = writeln!(md, "| parse errors | {} |", l.parse_errors);
            let _ = writeln!(md, "| unknown message ids | {} |", l.unknown_msgids);
            let _ = writeln!(md, "| signature errors | {} |", l.signature_errors);
            let _ = writeln!(md, "| bytes received | {} |", l.bytes_received);
            let _ = writeln!(md, "| reconnects | {} |", l.reconnects);
            let _ = writeln!(md, "| connected at the end | {} |\n", l.connected);
            if !l.peers.is_empty() {
                let _ = writeln!(
                    md,
                    "| sysid/compid | frames | lost | loss | CRC errors |\n|---|---|---|---|---|"
                );
                for p in &l.peers {
                    let _ = writeln!(
                        md,
                        "| {}/{} | {} | {} | {} | {} |",
                        p.sysid,
                        p.compid,
                        p.frames_received,
                        p.frames_lost,
                        pct(p.loss_fraction),
                        p.crc_errors
                    );
                }
                let _ = writeln!(md);
            }
        }
    }

    // Input.
    let _ = writeln!(md, "## Input\n");
    let _ = writeln!(md, "| topic | type | messages |\n|---|---|---|");
    for t in &src.topics {
        let _ = writeln!(md, "| `{}` | `{}` | {} |", t.name, t.type_name, t.messages);
    }
    let _ = writeln!(md);
    if let Some(t) = &src.tlog {
        let _ = writeln!(
            md,
            "tlog: {} records, {} bytes read, {} damaged stretch(es) ({} bytes), {} frames of \
             unknown message ids.\n",
            t.records, t.bytes_read, t.damaged, t.damaged_bytes, t.unknown_msgid
        );
    }
    if r.has_problems() {
        let _ = writeln!(md, "### Input problems\n");
        for p in &src.problems {
            let _ = writeln!(md, "- {}", p.message);
        }
        if src.problems_not_listed > 0 {
            let _ = writeln!(md, "- ... and {} more", src.problems_not_listed);
        }
        let _ = writeln!(md);
    }
    md
}

/// The short terminal summary: deployment time of each unit, lock states and energies, peak
/// loads against limits with margins, link statistics, where the report is.
pub fn text_summary(r: &FlightReport) -> String {
    let mut t = String::new();
    let s = &r.loads;
    let src = &r.source;
    let _ = writeln!(
        t,
        "{}: {} ({}), {} messages, {:.1} s",
        title(r),
        src.path.display(),
        src.kind,
        src.messages,
        src.duration_s
    );
    match &r.deployment {
        Some(d) => {
            let _ = writeln!(
                t,
                "Deployment: {} ({} units{}), deployment time {} s",
                d.phase,
                d.unit_count,
                if d.model.is_empty() {
                    String::new()
                } else {
                    format!(", {} model", d.model)
                },
                f(d.fully_deployed_time_s, 4)
            );
            for u in &d.units {
                let _ = writeln!(
                    t,
                    "  unit {:>2}: {:<11} at {:>8} s, kinetic energy {} J (snap-fit {} J)",
                    u.index,
                    u.lock_state,
                    f(u.lock_time_s, 4),
                    f(u.lock_kinetic_energy_j, 5),
                    f(u.snap_fit_energy_j, 5)
                );
            }
        }
        None => {
            let _ = writeln!(t, "Deployment: no deployment data");
        }
    }
    let th = &s.thresholds;
    let _ = writeln!(
        t,
        "Loads: {} samples; n_z max {} g at {} s (limit {:+.2} g), min {} g at {} s (limit {:+.2} g)",
        s.samples,
        fs(s.n_max, 3),
        f(s.t_n_max_s, 3),
        th.limit_positive_g,
        fs(s.n_min, 3),
        f(s.t_n_min_s, 3),
        th.limit_negative_g
    );
    let _ = writeln!(
        t,
        "  margins of safety: smallest {} ({}); load {}, skeleton {}, skin {}",
        fs(s.min_margin_of_safety, 3),
        s.min_margin_component
            .map_or("n/a".into(), |k| format!("{k:?}").to_lowercase()),
        margin(r, "load"),
        margin(r, "skeleton"),
        margin(r, "skin")
    );
    let kinds: Vec<String> = s
        .events_by_kind
        .iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect();
    let _ = writeln!(t, "  episodes: {}", kinds.join(", "));
    if let Some(l) = &r.link {
        let _ = writeln!(
            t,
            "Link: {} frames, {} lost ({}), {} CRC errors, {} parse errors ({})",
            l.frames_received,
            l.frames_lost,
            pct(l.loss_fraction),
            l.crc_errors,
            l.parse_errors,
            l.source
        );
    }
    if let Some(v) = &r.vehicle {
        let _ = writeln!(
            t,
            "Vehicle: {} / {}, sysid {}, mode {}",
            v.vehicle_type_name, v.autopilot_name, v.sysid, v.mode
        );
    }
    if r.has_problems() {
        let _ = writeln!(
            t,
            "Input problems ({}):",
            src.problems.len() as u64 + src.problems_not_listed
        );
        for p in src.problems.iter().take(5) {
            let _ = writeln!(t, "  {}", p.message);
        }
    }
    if !r.files.is_empty() {
        let md = r
            .files
            .iter()
            .find(|p| p.ends_with(crate::builder::files::MARKDOWN))
            .or(r.files.first());
        if let Some(p) = md {
            let _ = writeln!(
                t,
                "Report: {} ({} files in {})",
                p.display(),
                r.files.len(),
                p.parent()
                    .map_or_else(String::new, |d| d.display().to_string())
            );
        }
    }
    t
}

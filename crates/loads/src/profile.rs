//! Checks of a flight profile's report, for the cross-crate tests that fly the simulated UAV:
//! "+2.5 g and -1 g reached, nothing exceeded", and "this exceedance found with this peak".

use crate::monitor::{Event, EventKind};
use crate::report::ReportSummary;

/// Checks that the profile reached both limit load factors (to within `tolerance_g` \[g\], from
/// inside) and exceeded neither: no LIMIT_EXCEEDED, ULTIMATE_EXCEEDED or CRITICAL episode.
///
/// # Errors
/// Every failed condition, as a sentence with the figures.
pub fn check_limits_reached_not_exceeded(
    s: &ReportSummary,
    tolerance_g: f64,
) -> Result<(), Vec<String>> {
    let mut why = Vec::new();
    let t = &s.thresholds;
    match s.n_max {
        Some(n) if n >= t.limit_positive_g - tolerance_g => {}
        Some(n) => why.push(format!(
            "n_max {n:+.4} g does not reach the positive limit {:+.3} g (tolerance {tolerance_g} g)",
            t.limit_positive_g
        )),
        None => why.push("no samples".into()),
    }
    if let Some(n) = s.n_min
        && n > t.limit_negative_g + tolerance_g
    {
        why.push(format!(
                "n_min {n:+.4} g does not reach the negative limit {:+.3} g (tolerance {tolerance_g} g)",
                t.limit_negative_g
            ));
    }
    for k in [
        EventKind::LimitExceeded,
        EventKind::UltimateExceeded,
        EventKind::Critical,
    ] {
        let n = s.events_by_kind.get(k.name()).copied().unwrap_or(0);
        if n > 0 {
            let first = s.events.iter().find(|e| e.kind == k);
            why.push(format!(
                "{n} {} episode(s){}",
                k.name(),
                first.map_or(String::new(), |e| format!(", first: {}", e.description))
            ));
        }
    }
    if why.is_empty() { Ok(()) } else { Err(why) }
}

/// Finds the episode of `kind` whose peak is nearest `expected_peak_g` and checks it is within
/// `tolerance_g` \[g\].
///
/// # Errors
/// Why no episode matches.
pub fn check_exceedance(
    s: &ReportSummary,
    kind: EventKind,
    expected_peak_g: f64,
    tolerance_g: f64,
) -> Result<Event, String> {
    let best = s
        .events
        .iter()
        .filter(|e| e.kind == kind && !e.in_progress)
        .min_by(|a, b| {
            (a.peak_n_z - expected_peak_g)
                .abs()
                .total_cmp(&(b.peak_n_z - expected_peak_g).abs())
        });
    match best {
        None => Err(format!(
            "no {} episode (n_max {:?} g, n_min {:?} g)",
            kind.name(),
            s.n_max,
            s.n_min
        )),
        Some(e) if (e.peak_n_z - expected_peak_g).abs() <= tolerance_g => Ok(e.clone()),
        Some(e) => Err(format!(
            "nearest {} episode peaks at {:+.4} g, expected {expected_peak_g:+.4} +/- {tolerance_g} g: {}",
            kind.name(),
            e.peak_n_z,
            e.description
        )),
    }
}

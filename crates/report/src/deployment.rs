//! The wing deployment in a report: per-unit rod angle theta against time since release (from
//! `/wing/deployment_state`, decimated with a fixed bound so memory stays flat), the lock
//! instants, and the lock states, times and energies of the last `/wing/lock_status`.
//!
//! Angles: theta is the rod angle to the span line (paper sect. 3.1), pi/2 rad folded, 0 rad
//! expanded; plotted in degrees. Times: seconds after the release (the messages'
//! `time_since_release`, and `lock_time`), as in the paper's Figures 16-22.

use std::collections::BTreeMap;

use morphwing_msgs::msg::{LockStatus, UnitState, WingDeploymentState};
use plotters::prelude::*;
use serde::Serialize;

use crate::error::{ReportError, Result};

/// Points kept per unit for the plot (our choice: 4096; a 0.2 s deployment published at
/// wing_deploy_sim's 1 kHz is 200 points, so a deployment is kept whole; longer series are
/// thinned by halving, every other point at a time).
pub const DEFAULT_MAX_POINTS_PER_UNIT: usize = 4096;

/// Units tracked at most (wing_deploy_sim accepts 1..=64 units).
pub const MAX_UNITS: usize = 64;

/// A unit's lock state, as `morphwing_msgs/UnitState` names them.
pub fn lock_state_name(s: u8) -> &'static str {
    match s {
        UnitState::UNLOCKED => "UNLOCKED",
        UnitState::LOCKED => "LOCKED",
        UnitState::LOCK_FAILED => "LOCK_FAILED",
        _ => "UNKNOWN",
    }
}

/// A deployment phase, as `morphwing_msgs/WingDeploymentState` names them.
pub fn phase_name(p: u8) -> &'static str {
    match p {
        WingDeploymentState::STOWED => "STOWED",
        WingDeploymentState::DEPLOYING => "DEPLOYING",
        WingDeploymentState::DEPLOYED_LOCKED => "DEPLOYED_LOCKED",
        WingDeploymentState::FAULT => "FAULT",
        _ => "UNKNOWN",
    }
}

/// A series of (t, y) with at most `cap` points: when full, every other point is dropped and
/// only every `stride`-th new point is kept (stride doubles).
#[derive(Debug, Clone)]
struct Thinned {
    cap: usize,
    stride: u64,
    seen: u64,
    points: Vec<(f64, f64)>,
}

impl Thinned {
    fn new(cap: usize) -> Self {
        Thinned {
            cap: cap.max(4),
            stride: 1,
            seen: 0,
            points: Vec::new(),
        }
    }
    fn push(&mut self, t: f64, y: f64) {
        let keep = self.seen.is_multiple_of(self.stride);
        self.seen += 1;
        if !keep {
            return;
        }
        if self.points.len() >= self.cap {
            let mut i = 0;
            self.points.retain(|_| {
                i += 1;
                i % 2 == 1
            });
            self.stride *= 2;
            if !(self.seen - 1).is_multiple_of(self.stride) {
                return;
            }
        }
        self.points.push((t, y));
    }
}

/// One unit in the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnitSummary {
    /// Unit number, 1 = root unit.
    pub index: u16,
    /// `LOCKED`, `LOCK_FAILED` or `UNLOCKED`.
    pub lock_state: String,
    /// Lock instant after release \[s\] (the unit's deployment time); None while unlocked.
    pub lock_time_s: Option<f64>,
    /// Kinetic energy at the lock instant \[J\].
    pub lock_kinetic_energy_j: Option<f64>,
    /// Snap-fit energy absorption it was compared with \[J\] (from LockStatus).
    pub snap_fit_energy_j: Option<f64>,
    /// Last rod angle seen \[rad\].
    pub final_theta_rad: Option<f64>,
}

/// The deployment part of a report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DeploymentSummary {
    /// Dynamics model named by the deployment states (`coupled`, `nonlinear`, `paper-chain`).
    pub model: String,
    /// Number of units.
    pub unit_count: usize,
    /// The wing was released.
    pub released: bool,
    /// Every unit locked (last lock status or deployment state).
    pub all_locked: bool,
    /// Last phase (`STOWED`, `DEPLOYING`, `DEPLOYED_LOCKED`, `FAULT`).
    pub phase: String,
    /// Release instant, ns since the epoch of the stamps' clock (stamp - time_since_release).
    pub release_time_ns: Option<i64>,
    /// Release instant in the loads report's time base (seconds after its t0), if both known.
    pub release_time_rel_s: Option<f64>,
    /// Time after release at which the last unit locked \[s\]: the deployment time.
    pub fully_deployed_time_s: Option<f64>,
    /// Semi-span at the end (fixed inner plus morphing segment) \[m\].
    pub final_semi_span_m: Option<f64>,
    /// Span ratio at the end (semi-span / folded semi-span) \[1\].
    pub final_span_ratio: Option<f64>,
    /// Per unit, root first.
    pub units: Vec<UnitSummary>,
    /// Deployment-state messages used.
    pub deployment_states: u64,
    /// Lock-status messages used.
    pub lock_status_messages: u64,
    /// Further releases seen after the first (a restarted simulation, a second test point);
    /// only the first deployment is plotted.
    pub other_releases: u64,
}

/// Accumulates the deployment while streaming.
#[derive(Debug, Clone)]
pub struct DeploymentTracker {
    cap: usize,
    model: String,
    phase: u8,
    release_ns: Option<i64>,
    other_releases: u64,
    last_other_release_ns: Option<i64>,
    series: BTreeMap<u16, Thinned>,
    units: BTreeMap<u16, UnitState>,
    last_lock: Option<LockStatus>,
    semi_span: Option<f64>,
    span_ratio: Option<f64>,
    states: u64,
    locks: u64,
}

/// Two release instants closer than this are the same release \[ns\] (our choice: 50 ms; the
/// stamp and `time_since_release` of wing_deploy_sim agree to the sampling period, 1 ms).
const SAME_RELEASE_NS: i64 = 50_000_000;

impl Default for DeploymentTracker {
    fn default() -> Self {
        Self::new(DEFAULT_MAX_POINTS_PER_UNIT)
    }
}

impl DeploymentTracker {
    /// Keeps at most `max_points_per_unit` plot points per unit.
    pub fn new(max_points_per_unit: usize) -> Self {
        DeploymentTracker {
            cap: max_points_per_unit,
            model: String::new(),
            phase: WingDeploymentState::STOWED,
            release_ns: None,
            other_releases: 0,
            last_other_release_ns: None,
            series: BTreeMap::new(),
            units: BTreeMap::new(),
            last_lock: None,
            semi_span: None,
            span_ratio: None,
            states: 0,
            locks: 0,
        }
    }

    /// Whether anything was seen.
    pub fn is_empty(&self) -> bool {
        self.states == 0 && self.locks == 0
    }

    /// Adds a deployment state.
    pub fn push_state(&mut self, s: &WingDeploymentState) {
        self.states += 1;
        self.model.clone_from(&s.model);
        self.phase = s.phase;
        self.semi_span = Some(s.semi_span);
        self.span_ratio = Some(s.span_ratio);
        if s.phase == WingDeploymentState::STOWED {
            return;
        }
        let stamp = s.header.stamp.to_nanos();
        let rel = stamp.saturating_sub((s.time_since_release * 1e9).round() as i64);
        match self.release_ns {
            None => self.release_ns = Some(rel),
            Some(r) if (rel - r).abs() <= SAME_RELEASE_NS => {}
            Some(_) => {
                if self
                    .last_other_release_ns
                    .is_none_or(|o| (rel - o).abs() > SAME_RELEASE_NS)
                {
                    self.other_releases += 1;
                    self.last_other_release_ns = Some(rel);
                }
                return;
            }
        }
        for u in s.units.iter().take(MAX_UNITS) {
            self.series
                .entry(u.index)
                .or_insert_with(|| Thinned::new(self.cap))
                .push(s.time_since_release, u.theta);
            self.units.insert(u.index, u.clone());
        }
    }

    /// Adds a lock status (the last one gives the lock states, times and energies).
    pub fn push_lock_status(&mut self, l: &LockStatus) {
        self.locks += 1;
        self.last_lock = Some(l.clone());
    }

    /// The summary; `t0_ns` is the loads report's time origin (to place the release on it).
    pub fn summary(&self, t0_ns: Option<i64>) -> Option<DeploymentSummary> {
        if self.is_empty() {
            return None;
        }
        let finite = |v: f64| v.is_finite().then_some(v);
        let n_lock = self.last_lock.as_ref().map_or(0, |l| {
            l.lock_state
                .len()
                .max(l.lock_time.len())
                .max(usize::from(l.unit_count))
        });
        let n = n_lock.max(self.units.len()).min(MAX_UNITS);
        let mut units = Vec::with_capacity(n);
        for i in 0..n {
            let index = (i + 1) as u16;
            let st = self.units.get(&index);
            let lk = self.last_lock.as_ref();
            let pick = |v: Option<&Vec<f64>>| v.and_then(|v| v.get(i).copied()).and_then(finite);
            let lock_state = lk
                .and_then(|l| l.lock_state.get(i).copied())
                .or(st.map(|u| u.lock_state))
                .unwrap_or(UnitState::UNLOCKED);
            units.push(UnitSummary {
                index,
                lock_state: lock_state_name(lock_state).into(),
                lock_time_s: pick(lk.map(|l| &l.lock_time))
                    .or(st.and_then(|u| finite(u.lock_time))),
                lock_kinetic_energy_j: pick(lk.map(|l| &l.lock_kinetic_energy))
                    .or(st.and_then(|u| finite(u.lock_kinetic_energy))),
                snap_fit_energy_j: pick(lk.map(|l| &l.snap_fit_energy)),
                final_theta_rad: st.map(|u| u.theta),
            });
        }
        let released =
            self.last_lock.as_ref().is_some_and(|l| l.released) || self.release_ns.is_some();
        let all_locked = match &self.last_lock {
            Some(l) => l.all_locked,
            None => self.phase == WingDeploymentState::DEPLOYED_LOCKED,
        };
        let fully_deployed_time_s = if all_locked && !units.is_empty() {
            units
                .iter()
                .map(|u| u.lock_time_s)
                .try_fold(f64::NEG_INFINITY, |a, t| t.map(|t| a.max(t)))
        } else {
            None
        };
        // Without deployment states the release instant is not known (only the lock times
        // after it, from the lock status).
        let release_time_ns = self.release_ns;
        Some(DeploymentSummary {
            model: self.model.clone(),
            unit_count: n,
            released,
            all_locked,
            phase: if self.states > 0 {
                phase_name(self.phase).into()
            } else if all_locked {
                "DEPLOYED_LOCKED".into()
            } else if released {
                "DEPLOYING".into()
            } else {
                "STOWED".into()
            },
            release_time_ns,
            release_time_rel_s: match (release_time_ns, t0_ns) {
                (Some(r), Some(t0)) => Some((r - t0) as f64 * 1e-9),
                _ => None,
            },
            fully_deployed_time_s,
            final_semi_span_m: self.semi_span,
            final_span_ratio: self.span_ratio,
            units,
            deployment_states: self.states,
            lock_status_messages: self.locks,
            other_releases: self.other_releases,
        })
    }

    /// Points kept in memory (all units).
    pub fn points_kept(&self) -> usize {
        self.series.values().map(|s| s.points.len()).sum()
    }

    /// The deployment plot: theta of every unit (degrees) against time since release, with
    /// the lock instants marked (vertical line, dot at theta = 0 and the time), as an SVG
    /// document. `None` if no deployment state after a release was seen.
    ///
    /// # Errors
    /// [`ReportError::Plot`] if the drawing back-end fails.
    pub fn plot_svg(&self) -> Result<Option<String>> {
        if self.series.is_empty() {
            return Ok(None);
        }
        let Some(sum) = self.summary(None) else {
            return Ok(None);
        };
        let mut buf = String::new();
        {
            let root = SVGBackend::with_string(&mut buf, (1100, 620)).into_drawing_area();
            draw(self, &sum, &root).map_err(|message| ReportError::Plot {
                what: "deployment angles".into(),
                message,
            })?;
        }
        Ok(Some(buf))
    }
}

fn es<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn draw<DB: DrawingBackend>(
    tr: &DeploymentTracker,
    sum: &DeploymentSummary,
    root: &DrawingArea<DB, plotters::coord::Shift>,
) -> std::result::Result<(), String>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(es)?;
    let mut t_end: f64 = 0.0;
    for s in tr.series.values() {
        if let Some(&(t, _)) = s.points.last() {
            t_end = t_end.max(t);
        }
    }
    for u in &sum.units {
        if let Some(t) = u.lock_time_s {
            t_end = t_end.max(t);
        }
    }
    // Show the deployment itself: up to a little after the last lock when all locked.
    if let Some(t) = sum.fully_deployed_time_s {
        t_end = t_end.min((t * 1.25).max(t + 0.02));
    }
    let t_end = t_end.max(1e-3);
    let (y_lo, y_hi) = (-5.0, 95.0);
    let n = sum.unit_count;
    let title = format!(
        "Wing deployment: {} unit{}{}{}",
        n,
        if n == 1 { "" } else { "s" },
        if sum.model.is_empty() {
            String::new()
        } else {
            format!(", {} model", sum.model)
        },
        match sum.fully_deployed_time_s {
            Some(t) => format!(", all locked at {t:.4} s"),
            None => format!(", {}", sum.phase),
        }
    );
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_end, y_lo..y_hi)
        .map_err(es)?;
    chart
        .configure_mesh()
        .x_desc("time since release t [s]")
        .y_desc("rod angle theta [deg] (90 folded, 0 expanded)")
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(es)?;
    let last = tr.series.keys().next_back().copied().unwrap_or(1);
    for (k, (index, s)) in tr.series.iter().enumerate() {
        let color = Palette99::pick(k).to_rgba();
        let label = if *index == 1 && last > 1 {
            format!("unit {index} (root)")
        } else if *index == last && last > 1 {
            format!("unit {index} (tip)")
        } else {
            format!("unit {index}")
        };
        chart
            .draw_series(LineSeries::new(
                s.points
                    .iter()
                    .filter(|(t, _)| *t <= t_end)
                    .map(|&(t, th)| (t, th.to_degrees())),
                color.stroke_width(2),
            ))
            .map_err(es)?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    for (k, u) in sum.units.iter().enumerate() {
        let Some(t) = u.lock_time_s else { continue };
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(t, y_lo), (t, y_hi)],
                color.mix(0.35).stroke_width(1),
            )))
            .map_err(es)?;
        chart
            .draw_series(std::iter::once(Circle::new((t, 0.0), 5, color.filled())))
            .map_err(es)?;
        let text = if u.lock_state == "LOCK_FAILED" {
            format!("{t:.4} s FAILED")
        } else {
            format!("{t:.4} s")
        };
        let dy = (y_hi - y_lo) * (0.05 + 0.045 * k as f64);
        chart
            .draw_series(std::iter::once(Text::new(
                text,
                (t, dy),
                ("sans-serif", 13).into_font().color(&color),
            )))
            .map_err(es)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(es)?;
    root.present().map_err(es)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use morphwing_msgs::std_msgs::msg::Header;

    fn state(t_rel: f64, release_ns: i64, thetas: &[f64]) -> WingDeploymentState {
        WingDeploymentState {
            header: Header::new(release_ns + (t_rel * 1e9) as i64, "wing"),
            phase: WingDeploymentState::DEPLOYING,
            time_since_release: t_rel,
            model: "coupled".into(),
            units: thetas
                .iter()
                .enumerate()
                .map(|(i, &th)| UnitState {
                    index: i as u16 + 1,
                    theta: th,
                    lock_time: f64::NAN,
                    lock_kinetic_energy: f64::NAN,
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        }
    }

    #[test]
    fn memory_is_bounded_and_the_lock_status_wins() {
        let mut tr = DeploymentTracker::new(64);
        let r = 5_000_000_000;
        for i in 0..100_000 {
            let t = i as f64 * 1e-3;
            tr.push_state(&state(t, r, &[1.0 - t * 1e-5, 1.2]));
        }
        assert!(tr.points_kept() <= 2 * 64, "{}", tr.points_kept());
        assert!(tr.points_kept() >= 64, "{}", tr.points_kept());
        tr.push_lock_status(&LockStatus {
            unit_count: 2,
            locked_count: 2,
            released: true,
            all_locked: true,
            lock_state: vec![UnitState::LOCKED, UnitState::LOCK_FAILED],
            lock_time: vec![0.15, 0.18],
            lock_kinetic_energy: vec![0.01, 0.002],
            snap_fit_energy: vec![0.005, 0.005],
            ..Default::default()
        });
        let s = tr.summary(Some(r - 1_000_000_000)).unwrap();
        assert_eq!(s.units.len(), 2);
        assert_eq!(s.units[1].lock_state, "LOCK_FAILED");
        assert_eq!(s.fully_deployed_time_s, Some(0.18));
        assert_eq!(s.release_time_ns, Some(r));
        assert_eq!(s.release_time_rel_s, Some(1.0));
        let svg = tr.plot_svg().unwrap().unwrap();
        assert!(svg.contains("0.1800 s FAILED"));
    }

    #[test]
    fn a_second_release_is_counted_not_mixed_in() {
        let mut tr = DeploymentTracker::default();
        tr.push_state(&state(0.01, 1_000_000_000, &[1.0]));
        tr.push_state(&state(0.01, 9_000_000_000, &[1.5]));
        tr.push_state(&state(0.02, 9_000_000_000, &[1.4]));
        let s = tr.summary(None).unwrap();
        assert_eq!(s.other_releases, 1);
        assert_eq!(s.units[0].final_theta_rad, Some(1.0));
    }
}

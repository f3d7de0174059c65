//! The loads report: figures accumulated while streaming (constant memory except the bounded
//! event list and the bounded plot series), as JSON, as a markdown section and as SVG plots.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::limits::{Limits, MarginKind, Status};
use crate::monitor::{Evaluation, Event, EventKind};
use crate::vn::VnDiagram;

/// One point kept for the plots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlotPoint {
    /// Time \[s\].
    pub t_s: f64,
    /// Filtered load factor \[g\].
    pub n_z: f64,
    /// Airspeed \[m/s EAS\], if known.
    pub airspeed_mps: Option<f64>,
    /// Status of the sample.
    pub status: Status,
    /// Outside the V-n manoeuvring envelope (only with an airspeed).
    pub outside_envelope: bool,
}

#[derive(Debug, Clone)]
struct Bucket {
    index: u64,
    min: PlotPoint,
    max: PlotPoint,
    fastest: Option<PlotPoint>,
}

impl Bucket {
    fn merge(&mut self, o: &Bucket) {
        if o.min.n_z < self.min.n_z {
            self.min = o.min;
        }
        if o.max.n_z > self.max.n_z {
            self.max = o.max;
        }
        match (&self.fastest, &o.fastest) {
            (_, None) => {}
            (None, Some(f)) => self.fastest = Some(*f),
            (Some(a), Some(b)) => {
                if b.airspeed_mps > a.airspeed_mps {
                    self.fastest = Some(*b);
                }
            }
        }
    }
}

/// Min/max decimation into at most `capacity` time buckets. When full, the bucket width
/// doubles and neighbours merge, so the extremes of every stretch of time are kept.
#[derive(Debug, Clone)]
pub struct Decimator {
    capacity: usize,
    width_s: f64,
    origin_s: Option<f64>,
    buckets: Vec<Bucket>,
}

/// Initial bucket width \[s\]: finer than any IMU rate, so short records keep every sample.
const INITIAL_BUCKET_S: f64 = 1e-3;

impl Decimator {
    /// At most `capacity` buckets (each keeps up to three points).
    #[must_use]
    pub fn new(capacity: usize) -> Self {
        Decimator {
            capacity: capacity.max(2),
            width_s: INITIAL_BUCKET_S,
            origin_s: None,
            buckets: Vec::new(),
        }
    }

    /// Current bucket width \[s\].
    #[must_use]
    pub fn bucket_width_s(&self) -> f64 {
        self.width_s
    }

    /// Adds a point (times must not decrease).
    pub fn push(&mut self, p: PlotPoint) {
        let origin = *self.origin_s.get_or_insert(p.t_s);
        let index = ((p.t_s - origin) / self.width_s).floor().max(0.0) as u64;
        let fastest = p.airspeed_mps.map(|_| p);
        match self.buckets.last_mut() {
            Some(b) if b.index == index => b.merge(&Bucket {
                index,
                min: p,
                max: p,
                fastest,
            }),
            _ => {
                self.buckets.push(Bucket {
                    index,
                    min: p,
                    max: p,
                    fastest,
                });
                while self.buckets.len() > self.capacity {
                    self.coarsen();
                }
            }
        }
    }

    fn coarsen(&mut self) {
        self.width_s *= 2.0;
        let mut merged: Vec<Bucket> = Vec::with_capacity(self.buckets.len() / 2 + 1);
        for mut b in self.buckets.drain(..) {
            b.index /= 2;
            match merged.last_mut() {
                Some(m) if m.index == b.index => m.merge(&b),
                _ => merged.push(b),
            }
        }
        self.buckets = merged;
    }

    /// The kept points of the n_z trace in time order (per bucket its min and max), split into
    /// runs at gaps longer than `gap_s` \[s\].
    #[must_use]
    pub fn trace(&self, gap_s: f64) -> Vec<Vec<(f64, f64)>> {
        let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut last_t: Option<f64> = None;
        for b in &self.buckets {
            let (a, c) = if b.min.t_s <= b.max.t_s {
                (b.min, b.max)
            } else {
                (b.max, b.min)
            };
            for p in [a, c] {
                if last_t.is_some_and(|t| p.t_s - t > gap_s) || runs.is_empty() {
                    runs.push(Vec::new());
                }
                if let Some(run) = runs.last_mut()
                    && run.last() != Some(&(p.t_s, p.n_z))
                {
                    run.push((p.t_s, p.n_z));
                }
                last_t = Some(p.t_s);
            }
        }
        runs
    }

    /// The kept points that have an airspeed (per bucket its min, max and fastest).
    #[must_use]
    pub fn flight_points(&self) -> Vec<PlotPoint> {
        let mut out = Vec::new();
        for b in &self.buckets {
            for p in [Some(b.min), Some(b.max), b.fastest].into_iter().flatten() {
                if p.airspeed_mps.is_some() && out.last() != Some(&p) {
                    out.push(p);
                }
            }
        }
        out
    }
}

/// A value at a time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AtTime {
    /// The value.
    pub value: f64,
    /// Its time \[s\].
    pub t_s: f64,
}

/// The report figures (the `--json` object of the offline report).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReportSummary {
    /// Samples evaluated.
    pub samples: u64,
    /// First sample's time \[s\].
    pub t_start_s: Option<f64>,
    /// Last sample's time \[s\].
    pub t_end_s: Option<f64>,
    /// Last minus first sample time \[s\].
    pub duration_s: f64,
    /// Largest filtered n_z \[g\].
    pub n_max: Option<f64>,
    /// Smallest filtered n_z \[g\].
    pub n_min: Option<f64>,
    /// Time of `n_max` (first sample reaching it) \[s\].
    pub t_n_max_s: Option<f64>,
    /// Time of `n_min` \[s\].
    pub t_n_min_s: Option<f64>,
    /// Largest unfiltered n_z \[g\].
    pub n_raw_max: Option<f64>,
    /// Smallest unfiltered n_z \[g\].
    pub n_raw_min: Option<f64>,
    /// The filter used (`none`, `lowpass:5`, ...).
    pub filter: String,
    /// The limits used.
    pub limits: Limits,
    /// Thresholds derived from the limits.
    pub thresholds: Thresholds,
    /// Closed episodes, in opening order (at most `report.max_events`, the first to close).
    pub events: Vec<Event>,
    /// Episodes by kind name (all, including any left out of `events`).
    pub events_by_kind: BTreeMap<String, u64>,
    /// Episodes not kept in `events` because the list was full.
    pub events_dropped: u64,
    /// Smallest margin of safety over all samples \[1\].
    pub min_margin_of_safety: Option<f64>,
    /// Time of the smallest margin \[s\].
    pub t_min_margin_s: Option<f64>,
    /// Which margin it was (`load`, `skeleton`, `skin`).
    pub min_margin_component: Option<MarginKind>,
    /// n_z at the smallest margin \[g\].
    pub n_at_min_margin: Option<f64>,
    /// Smallest load, skeleton and skin margins separately \[1\].
    pub min_margins: BTreeMap<String, AtTime>,
    /// Largest estimated skeleton stress \[Pa\].
    pub max_skeleton_stress_pa: Option<f64>,
    /// Largest estimated skin deflection \[m\].
    pub max_skin_deflection_m: Option<f64>,
    /// Samples by status name.
    pub counts_by_status: BTreeMap<String, u64>,
    /// Samples evaluated while the wing was released and not every unit locked.
    pub samples_released_unlocked: u64,
    /// Samples with an airspeed.
    pub samples_with_airspeed: u64,
    /// Largest airspeed \[m/s EAS\] and its time.
    pub airspeed_max: Option<AtTime>,
    /// Samples (with an airspeed) outside the V-n manoeuvring envelope.
    pub samples_outside_envelope: u64,
    /// The V-n diagram's characteristic values.
    pub vn: VnDiagram,
}

/// Thresholds derived from the limits \[g, Pa, m\].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// Positive warning level \[g\].
    pub warning_positive_g: f64,
    /// Negative warning level \[g\].
    pub warning_negative_g: f64,
    /// Positive limit \[g\].
    pub limit_positive_g: f64,
    /// Negative limit \[g\].
    pub limit_negative_g: f64,
    /// Positive ultimate \[g\].
    pub ultimate_positive_g: f64,
    /// Negative ultimate \[g\].
    pub ultimate_negative_g: f64,
    /// Skeleton allowable \[Pa\].
    pub skeleton_allowable_pa: f64,
    /// Skin deflection allowable \[m\].
    pub skin_deflection_allowable_m: f64,
    /// Carries-load threshold for CRITICAL \[g\].
    pub carries_load_threshold_g: f64,
}

/// The accumulating report. Feed it every [`Evaluation`] (and the events of
/// [`crate::LoadMonitor::finish`]); or use [`crate::LoadAnalysis`], which does both.
#[derive(Debug, Clone)]
pub struct LoadReport {
    limits: Limits,
    vn: VnDiagram,
    samples: u64,
    t_start: Option<f64>,
    t_end: Option<f64>,
    n_max: Option<AtTime>,
    n_min: Option<AtTime>,
    n_raw_max: Option<f64>,
    n_raw_min: Option<f64>,
    min_margin: Option<(AtTime, MarginKind, f64)>,
    min_margins: [Option<AtTime>; 3],
    counts: [u64; 4],
    released_unlocked: u64,
    events: Vec<Event>,
    events_by_kind: [u64; 4],
    events_dropped: u64,
    with_airspeed: u64,
    airspeed_max: Option<AtTime>,
    outside: u64,
    series: Decimator,
}

fn update_max(slot: &mut Option<AtTime>, value: f64, t_s: f64) {
    if slot.is_none_or(|s| value > s.value) {
        *slot = Some(AtTime { value, t_s });
    }
}

fn update_min(slot: &mut Option<AtTime>, value: f64, t_s: f64) {
    if slot.is_none_or(|s| value < s.value) {
        *slot = Some(AtTime { value, t_s });
    }
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

impl LoadReport {
    /// An empty report against `limits` (whose `monitor.filter` is the filter in use).
    #[must_use]
    pub fn new(limits: &Limits) -> Self {
        LoadReport {
            vn: VnDiagram::new(&limits.aircraft, &limits.load_factor),
            series: Decimator::new(limits.report.plot_buckets),
            limits: limits.clone(),
            samples: 0,
            t_start: None,
            t_end: None,
            n_max: None,
            n_min: None,
            n_raw_max: None,
            n_raw_min: None,
            min_margin: None,
            min_margins: [None; 3],
            counts: [0; 4],
            released_unlocked: 0,
            events: Vec::new(),
            events_by_kind: [0; 4],
            events_dropped: 0,
            with_airspeed: 0,
            airspeed_max: None,
            outside: 0,
        }
    }

    /// The limits the report was made against.
    #[must_use]
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The V-n diagram of those limits.
    #[must_use]
    pub fn vn(&self) -> &VnDiagram {
        &self.vn
    }

    /// The decimated series kept for the plots.
    #[must_use]
    pub fn series(&self) -> &Decimator {
        &self.series
    }

    /// The closed events kept.
    #[must_use]
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// Adds one evaluated sample (and records the closing events it carries).
    pub fn add(&mut self, e: &Evaluation) {
        self.samples += 1;
        self.t_start.get_or_insert(e.t_s);
        self.t_end = Some(e.t_s);
        update_max(&mut self.n_max, e.n_z, e.t_s);
        update_min(&mut self.n_min, e.n_z, e.t_s);
        self.n_raw_max = Some(self.n_raw_max.map_or(e.n_z_raw, |v| v.max(e.n_z_raw)));
        self.n_raw_min = Some(self.n_raw_min.map_or(e.n_z_raw, |v| v.min(e.n_z_raw)));
        if e.margin_of_safety.is_finite()
            && self
                .min_margin
                .is_none_or(|(m, _, _)| e.margin_of_safety < m.value)
        {
            self.min_margin = Some((
                AtTime {
                    value: e.margin_of_safety,
                    t_s: e.t_s,
                },
                e.margin_governing,
                e.n_z,
            ));
        }
        for (slot, v) in self.min_margins.iter_mut().zip([
            e.margin_of_safety_load,
            e.margin_of_safety_skeleton,
            e.margin_of_safety_skin,
        ]) {
            if v.is_finite() {
                update_min(slot, v, e.t_s);
            }
        }
        self.counts[e.status as usize] += 1;
        if e.wing_released == Some(true) && e.wing_locked == Some(false) {
            self.released_unlocked += 1;
        }
        let mut outside = false;
        if let Some(v) = e.airspeed_mps {
            self.with_airspeed += 1;
            update_max(&mut self.airspeed_max, v, e.t_s);
            outside = !self.vn.contains(v, e.n_z);
            if outside {
                self.outside += 1;
            }
        }
        self.series.push(PlotPoint {
            t_s: e.t_s,
            n_z: e.n_z,
            airspeed_mps: e.airspeed_mps,
            status: e.status,
            outside_envelope: outside,
        });
        for ev in &e.events {
            if !ev.in_progress {
                self.add_closed_event(ev);
            }
        }
    }

    /// Records events (e.g. those of [`crate::LoadMonitor::finish`]); opening messages
    /// (`in_progress`) are ignored, closing ones kept.
    pub fn add_events(&mut self, events: &[Event]) {
        for ev in events.iter().filter(|e| !e.in_progress) {
            self.add_closed_event(ev);
        }
    }

    fn add_closed_event(&mut self, ev: &Event) {
        self.events_by_kind[ev.kind as usize - 1] += 1;
        if self.events.len() < self.limits.report.max_events {
            self.events.push(ev.clone());
        } else {
            self.events_dropped += 1;
        }
    }

    /// The figures of the report.
    #[must_use]
    pub fn summary(&self) -> ReportSummary {
        let l = &self.limits;
        let kinds = [
            EventKind::Warning,
            EventKind::LimitExceeded,
            EventKind::UltimateExceeded,
            EventKind::Critical,
        ];
        let statuses = [
            Status::Ok,
            Status::Warning,
            Status::LimitExceeded,
            Status::UltimateExceeded,
        ];
        let mut min_margins = BTreeMap::new();
        for (name, m) in ["load", "skeleton", "skin"].iter().zip(self.min_margins) {
            if let Some(m) = m {
                min_margins.insert((*name).to_string(), m);
            }
        }
        let n_abs_max = match (self.n_max, self.n_min) {
            (Some(a), Some(b)) => Some(a.value.abs().max(b.value.abs())),
            _ => None,
        };
        ReportSummary {
            samples: self.samples,
            t_start_s: self.t_start,
            t_end_s: self.t_end,
            duration_s: match (self.t_start, self.t_end) {
                (Some(a), Some(b)) => b - a,
                _ => 0.0,
            },
            n_max: self.n_max.map(|a| a.value),
            n_min: self.n_min.map(|a| a.value),
            t_n_max_s: self.n_max.map(|a| a.t_s),
            t_n_min_s: self.n_min.map(|a| a.t_s),
            n_raw_max: self.n_raw_max,
            n_raw_min: self.n_raw_min,
            filter: l.monitor.filter.to_string(),
            limits: l.clone(),
            thresholds: Thresholds {
                warning_positive_g: l.warning_positive_g(),
                warning_negative_g: l.warning_negative_g(),
                limit_positive_g: l.load_factor.limit_positive_g,
                limit_negative_g: l.load_factor.limit_negative_g,
                ultimate_positive_g: l.ultimate_positive_g(),
                ultimate_negative_g: l.ultimate_negative_g(),
                skeleton_allowable_pa: l.skeleton_allowable_pa(),
                skin_deflection_allowable_m: l.skin_deflection_allowable_m(),
                carries_load_threshold_g: l.monitor.carries_load_threshold_g,
            },
            events: {
                // In opening order (ids are given when episodes open).
                let mut ev = self.events.clone();
                ev.sort_by_key(|e| e.id);
                ev
            },
            events_by_kind: kinds
                .iter()
                .map(|k| (k.name().to_string(), self.events_by_kind[*k as usize - 1]))
                .collect(),
            events_dropped: self.events_dropped,
            min_margin_of_safety: self.min_margin.and_then(|(m, _, _)| finite(m.value)),
            t_min_margin_s: self.min_margin.map(|(m, _, _)| m.t_s),
            min_margin_component: self.min_margin.map(|(_, k, _)| k),
            n_at_min_margin: self.min_margin.map(|(_, _, n)| n),
            min_margins,
            max_skeleton_stress_pa: n_abs_max.map(|n| l.skeleton_stress_pa(n)),
            max_skin_deflection_m: n_abs_max.map(|n| l.skin_deflection_m(n)),
            counts_by_status: statuses
                .iter()
                .map(|s| (s.name().to_string(), self.counts[*s as usize]))
                .collect(),
            samples_released_unlocked: self.released_unlocked,
            samples_with_airspeed: self.with_airspeed,
            airspeed_max: self.airspeed_max,
            samples_outside_envelope: self.outside,
            vn: self.vn.clone(),
        }
    }

    /// The summary as pretty-printed JSON (non-finite numbers print as `null`).
    #[must_use]
    pub fn to_json(&self) -> String {
        // Serialising plain structs of numbers and strings cannot fail.
        serde_json::to_string_pretty(&self.summary()).unwrap_or_else(|e| {
            tracing::error!("report JSON: {e}");
            String::from("{}")
        })
    }

    /// The summary as a JSON value (to embed in a larger report).
    #[must_use]
    pub fn to_json_value(&self) -> serde_json::Value {
        serde_json::to_value(self.summary()).unwrap_or(serde_json::Value::Null)
    }

    /// A markdown section (`## Structural loads`) with the figures, limits, events, assumptions,
    /// and links to the plots named `time_plot` and `vn_plot` (relative paths) if given.
    #[must_use]
    pub fn to_markdown(&self, time_plot: Option<&str>, vn_plot: Option<&str>) -> String {
        use std::fmt::Write as _;
        let s = self.summary();
        let l = &self.limits;
        let f = |v: Option<f64>, d: usize| v.map_or("n/a".to_string(), |v| format!("{v:.d$}"));
        let mut md = String::new();
        let _ = writeln!(md, "## Structural loads\n");
        let _ = writeln!(md, "| figure | value |\n|---|---|");
        let _ = writeln!(md, "| samples | {} |", s.samples);
        let _ = writeln!(md, "| duration | {:.3} s |", s.duration_s);
        let _ = writeln!(md, "| filter | `{}` |", s.filter);
        let _ = writeln!(
            md,
            "| n_z max | {} g at {} s |",
            f(s.n_max, 3),
            f(s.t_n_max_s, 3)
        );
        let _ = writeln!(
            md,
            "| n_z min | {} g at {} s |",
            f(s.n_min, 3),
            f(s.t_n_min_s, 3)
        );
        let _ = writeln!(
            md,
            "| raw n_z max / min | {} / {} g |",
            f(s.n_raw_max, 3),
            f(s.n_raw_min, 3)
        );
        let _ = writeln!(
            md,
            "| min margin of safety | {} ({}) at {} s, n_z {} g |",
            f(s.min_margin_of_safety, 3),
            s.min_margin_component
                .map_or("n/a".into(), |k| format!("{k:?}").to_lowercase()),
            f(s.t_min_margin_s, 3),
            f(s.n_at_min_margin, 3)
        );
        let _ = writeln!(
            md,
            "| max skeleton stress (est.) | {} MPa (allowable {:.1} MPa) |",
            f(s.max_skeleton_stress_pa.map(|v| v / 1e6), 3),
            l.skeleton_allowable_pa() / 1e6
        );
        let _ = writeln!(
            md,
            "| max skin deflection (est.) | {} mm (allowable {:.2} mm) |",
            f(s.max_skin_deflection_m.map(|v| v * 1e3), 3),
            l.skin_deflection_allowable_m() * 1e3
        );
        let counts: Vec<String> = s
            .counts_by_status
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        let _ = writeln!(md, "| samples by status | {} |", counts.join(", "));
        let kinds: Vec<String> = s
            .events_by_kind
            .iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        let _ = writeln!(md, "| episodes | {} |", kinds.join(", "));
        let _ = writeln!(
            md,
            "| samples with airspeed / outside the V-n envelope | {} / {} |",
            s.samples_with_airspeed, s.samples_outside_envelope
        );
        let _ = writeln!(
            md,
            "| samples released and not locked | {} |\n",
            s.samples_released_unlocked
        );

        let t = &s.thresholds;
        let _ = writeln!(md, "### Limits\n");
        let _ = writeln!(md, "| | positive | negative |\n|---|---|---|");
        let _ = writeln!(
            md,
            "| warning ({} x limit) | {:+.3} g | {:+.3} g |",
            l.load_factor.warning_fraction, t.warning_positive_g, t.warning_negative_g
        );
        let _ = writeln!(
            md,
            "| limit (paper sect. 5) | {:+.3} g | {:+.3} g |",
            t.limit_positive_g, t.limit_negative_g
        );
        let _ = writeln!(
            md,
            "| ultimate (x {}) | {:+.3} g | {:+.3} g |\n",
            l.load_factor.factor_of_safety, t.ultimate_positive_g, t.ultimate_negative_g
        );
        let vn = &s.vn;
        let _ = writeln!(
            md,
            "V-n: V_S1 {:.2} m/s, V_A {:.2} m/s, V_C {:.2} m/s, V_D {:.2} m/s (EAS); gust \
             load factors {:+.2} / {:+.2} g at V_C ({} m/s gust), {:+.2} / {:+.2} g at V_D \
             ({} m/s); K_g {:.3}, mu {:.2}.\n",
            vn.v_s1_mps,
            vn.v_a_mps,
            vn.v_c_mps,
            vn.v_d_mps,
            vn.gust_n_at_vc.0,
            vn.gust_n_at_vc.1,
            vn.gust_vc_mps,
            vn.gust_n_at_vd.0,
            vn.gust_n_at_vd.1,
            vn.gust_vd_mps,
            vn.gust_alleviation_factor,
            vn.gust_mass_ratio
        );

        let _ = writeln!(md, "### Events\n");
        if s.events.is_empty() {
            let _ = writeln!(md, "No episode beyond a threshold.\n");
        } else {
            let _ = writeln!(
                md,
                "| id | kind | start [s] | end [s] | duration [s] | peak n_z [g] | at [s] | \
                 threshold [g] | wing locked |\n|---|---|---|---|---|---|---|---|---|"
            );
            for e in &s.events {
                let _ = writeln!(
                    md,
                    "| {} | {} | {:.3} | {:.3}{} | {:.3} | {:+.3} | {:.3} | {:+.3} | {} |",
                    e.id,
                    e.kind.name(),
                    e.start_s,
                    e.end_s,
                    if e.truncated { " (end of data)" } else { "" },
                    e.duration_s,
                    e.peak_n_z,
                    e.peak_time_s,
                    e.limit_g,
                    match e.wing_locked {
                        Some(true) => "yes",
                        Some(false) => "**no**",
                        None => "unknown",
                    }
                );
            }
            if s.events_dropped > 0 {
                let _ = writeln!(
                    md,
                    "\n{} more episodes were counted but not listed (report.max_events).",
                    s.events_dropped
                );
            }
            let _ = writeln!(md);
        }
        if let Some(p) = time_plot {
            let _ = writeln!(md, "![n_z against time]({p})\n");
        }
        if let Some(p) = vn_plot {
            let _ = writeln!(md, "![V-n diagram with the flight points]({p})\n");
        }
        let fr = &l.fsi_reference;
        let _ = writeln!(md, "### Assumptions\n");
        let _ = writeln!(
            md,
            "- Skeleton stress and skin deflection scale linearly with |n_z| from the FSI case \
             of paper sect. 4.3 ({:.3} MPa, {:.2} mm), taken to correspond to n_ref = {} g (the \
             lift of the FSI flow conditions on the Table 1 aircraft; see limits.yaml).",
            fr.skeleton_stress_pa / 1e6,
            fr.skin_deflection_m * 1e3,
            fr.reference_load_factor_g
        );
        let _ = writeln!(
            md,
            "- Skin criterion {} % of a {} m chord = {:.2} mm (the paper's printed check uses \
             400 mm; Table 1's chord is 0.20 m).",
            fr.skin_criterion_fraction * 100.0,
            fr.skin_criterion_chord_m,
            l.skin_deflection_allowable_m() * 1e3
        );
        let _ = writeln!(
            md,
            "- Thresholds are strict (n_z equal to a limit is within it, allowing for the float32 \
             rounding of the telemetry: 2^-23 of the threshold); episodes run from the \
             first sample beyond to the first sample back within; CRITICAL = |n_z| > {} g while \
             released and not every unit locked.",
            l.monitor.carries_load_threshold_g
        );
        let _ = writeln!(
            md,
            "- Airspeeds are equivalent airspeeds; V-n with C_L,max {}, C_L,min {}, lift-curve \
             slope {} /rad, rho {} kg/m^3.",
            l.aircraft.cl_max,
            l.aircraft.cl_min,
            l.aircraft.lift_curve_slope_per_rad,
            l.aircraft.air_density_kgpm3
        );
        md
    }

    /// Writes `report.json`, `report.md`, `load_factor.svg` and `vn_diagram.svg` into `dir`
    /// (created if missing) and returns their paths.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file that could not be written; [`Error::Plot`].
    pub fn write_files(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir).map_err(|source| Error::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let files = [
            ("report.json", self.to_json() + "\n"),
            (
                "report.md",
                format!(
                    "# Flight loads report\n\n{}",
                    self.to_markdown(Some("load_factor.svg"), Some("vn_diagram.svg"))
                ),
            ),
            ("load_factor.svg", crate::plot::time_plot_svg(self)?),
            ("vn_diagram.svg", crate::plot::vn_plot_svg(self)?),
        ];
        let mut out = Vec::new();
        for (name, text) in files {
            let path = dir.join(name);
            std::fs::write(&path, text).map_err(|source| Error::Io {
                path: path.clone(),
                source,
            })?;
            out.push(path);
        }
        Ok(out)
    }
}

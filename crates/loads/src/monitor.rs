//! The streaming load monitor: one sample in, one [`Evaluation`] out, with the events that
//! started or ended at that sample.
//!
//! Episodes. For each side (positive, negative) and each threshold (warning fraction x limit,
//! limit, ultimate) an episode is a run of consecutive samples whose (filtered) `n_z` is beyond
//! the threshold (strictly, and by more than the float32 rounding of the telemetry:
//! [`crate::limits::THRESHOLD_TOLERANCE`]). The thresholds nest: a pull to +3 g gives a WARNING episode (from
//! the first sample above +2.25 g to the first back at or below it) and, inside it, a
//! LIMIT_EXCEEDED episode (above +2.5 g). Each episode has:
//! - `start_s`: its first sample beyond the threshold;
//! - `end_s`: the first sample back within the threshold (with `monitor.hysteresis_g` > 0: back
//!   within threshold minus hysteresis), or the end of data for episodes closed by
//!   [`LoadMonitor::finish`] (`truncated`);
//! - `duration_s = end_s - start_s`, `peak_n_z` (largest |n_z|, signed; the first sample reaching
//!   it) and `peak_time_s`, `limit_g` the threshold crossed (signed).
//!
//! An episode is announced (an [`Event`] with `in_progress` true and `end_s == start_s`) at its
//! first sample and closed (`in_progress` false) at its end, with the same `id`. With
//! `monitor.min_duration_s` > 0 an episode is announced only once it has lasted that long, and
//! one that ends sooner is dropped.
//!
//! CRITICAL: the wing carries load (`|n_z|` > `monitor.carries_load_threshold_g`) while
//! released but not every unit locked, as last set by [`LoadMonitor::set_wing_state`]. A stowed
//! wing (not released: folded and held by the dragrope, so its units are not meant to be
//! locked and it is not the lifting surface) is never CRITICAL; nor is a wing whose state was
//! never reported.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::filter::{Filter, FilterSpec};
use crate::limits::{Limits, MarginKind, Status, effective_threshold};

/// One load-factor sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadSample {
    /// Time of the sample on its own clock \[s\] (e.g. the IMU header stamp).
    pub t_s: f64,
    /// Unfiltered load factor \[g\] (see [`crate::accel`]).
    pub n_z_raw: f64,
    /// Equivalent airspeed at the sample \[m/s\], if known; otherwise the last one given to
    /// [`LoadMonitor::set_airspeed`] (if not older than `monitor.airspeed_max_age_s`) is used.
    pub airspeed_mps: Option<f64>,
}

/// The morphing wing's state as `/wing/lock_status` reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WingState {
    /// The wing has been released from its stowed (folded, dragrope-held) state.
    pub released: bool,
    /// Every unit's snap-fit lock has engaged.
    pub all_locked: bool,
}

/// Kind of an episode: the values are those of `morphwing_msgs/OverloadEvent.kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum EventKind {
    /// Beyond the warning fraction of a limit load factor.
    Warning = 1,
    /// Beyond a limit load factor.
    LimitExceeded = 2,
    /// Beyond an ultimate load factor.
    UltimateExceeded = 3,
    /// The wing carried load while released and not every unit locked.
    Critical = 4,
}

impl EventKind {
    /// The `OverloadEvent.kind` constant.
    #[must_use]
    pub fn as_u8(self) -> u8 {
        self as u8
    }

    /// The name as in the .msg constants.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Warning => "WARNING",
            EventKind::LimitExceeded => "LIMIT_EXCEEDED",
            EventKind::UltimateExceeded => "ULTIMATE_EXCEEDED",
            EventKind::Critical => "CRITICAL",
        }
    }
}

/// One episode (field for field `morphwing_msgs/OverloadEvent`, plus `id`, `truncated` and
/// `samples`). Times are on the samples' clock \[s\].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Episode number, shared by its opening and closing messages (from 1, in opening order).
    pub id: u64,
    /// Kind.
    pub kind: EventKind,
    /// Human-readable summary.
    pub description: String,
    /// First sample beyond the threshold \[s\].
    pub start_s: f64,
    /// First sample back within the threshold, or the end of data \[s\]; `start_s` while in
    /// progress.
    pub end_s: f64,
    /// `end_s - start_s` \[s\].
    pub duration_s: f64,
    /// Largest |n_z| during the episode, with its sign \[g\].
    pub peak_n_z: f64,
    /// Time of `peak_n_z` \[s\].
    pub peak_time_s: f64,
    /// The threshold crossed, with its sign \[g\].
    pub limit_g: f64,
    /// Every unit was locked during the whole episode: `Some(true)`; a unit was unlocked at
    /// some sample: `Some(false)`; no lock status known at some sample: `None` (publish false).
    pub wing_locked: Option<bool>,
    /// True in the opening message, false in the closing one.
    pub in_progress: bool,
    /// Closed by the end of data rather than by a sample back within the threshold.
    pub truncated: bool,
    /// Samples in the episode so far (beyond the threshold, or in the hysteresis band).
    pub samples: u64,
}

/// The monitor's verdict on one sample (field for field `morphwing_msgs/LoadFactor`, plus the
/// events that started or ended at it).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// Time of the sample \[s\].
    pub t_s: f64,
    /// Load factor after the filter, used for every comparison \[g\].
    pub n_z: f64,
    /// Unfiltered load factor \[g\].
    pub n_z_raw: f64,
    /// Positive limit load factor \[g\].
    pub limit_positive: f64,
    /// Negative limit load factor \[g\].
    pub limit_negative: f64,
    /// Positive ultimate load factor \[g\].
    pub ultimate_positive: f64,
    /// Negative ultimate load factor \[g\].
    pub ultimate_negative: f64,
    /// Estimated peak skeleton stress \[Pa\].
    pub skeleton_stress: f64,
    /// Skeleton allowable (PLA yield) \[Pa\].
    pub skeleton_allowable: f64,
    /// Estimated peak skin deflection \[m\].
    pub skin_deflection: f64,
    /// Skin deflection allowable \[m\].
    pub skin_deflection_allowable: f64,
    /// Load-factor margin against the limit on the side of n_z \[1\] (+inf at 0 g).
    pub margin_of_safety_load: f64,
    /// Skeleton margin \[1\].
    pub margin_of_safety_skeleton: f64,
    /// Skin margin \[1\].
    pub margin_of_safety_skin: f64,
    /// Smallest margin \[1\].
    pub margin_of_safety: f64,
    /// Which margin is the smallest.
    pub margin_governing: MarginKind,
    /// Status from `n_z`.
    pub status: Status,
    /// Every unit locked at this sample; `None` if no lock status has been reported.
    pub wing_locked: Option<bool>,
    /// Released at this sample; `None` if no wing state has been reported.
    pub wing_released: Option<bool>,
    /// Airspeed attached to the sample \[m/s EAS\].
    pub airspeed_mps: Option<f64>,
    /// Events that started (in progress) or ended (closed) at this sample, closings first.
    pub events: Vec<Event>,
}

#[derive(Debug, Clone)]
struct Open {
    id: Option<u64>,
    start_s: f64,
    peak_n_z: f64,
    peak_time_s: f64,
    wing_locked: Option<bool>,
    samples: u64,
}

#[derive(Debug, Clone)]
struct Tracker {
    kind: EventKind,
    /// Signed threshold; for CRITICAL the magnitude (the sign comes from the peak).
    threshold: f64,
    open: Option<Open>,
}

fn fold_locked(acc: Option<bool>, s: Option<bool>) -> Option<bool> {
    match (acc, s) {
        (Some(false), _) | (_, Some(false)) => Some(false),
        (None, _) | (_, None) => None,
        (Some(true), Some(true)) => Some(true),
    }
}

impl Tracker {
    fn signed_limit(&self, peak: f64) -> f64 {
        if self.kind == EventKind::Critical {
            self.threshold.copysign(peak)
        } else {
            self.threshold
        }
    }

    fn event(&self, o: &Open, id: u64, end_s: f64, in_progress: bool, truncated: bool) -> Event {
        let limit_g = self.signed_limit(o.peak_n_z);
        let side = if limit_g >= 0.0 { "above" } else { "below" };
        let lock = match o.wing_locked {
            Some(true) => "wing locked",
            Some(false) => "wing NOT locked",
            None => "wing lock status unknown",
        };
        let what = match self.kind {
            EventKind::Warning => format!("n_z {side} the warning level {limit_g:+.3} g"),
            EventKind::LimitExceeded => format!("n_z {side} the limit load factor {limit_g:+.3} g"),
            EventKind::UltimateExceeded => {
                format!("n_z {side} the ultimate load factor {limit_g:+.3} g")
            }
            EventKind::Critical => format!(
                "wing carrying load (|n_z| > {:.3} g) while released and not every unit locked",
                self.threshold
            ),
        };
        let duration_s = end_s - o.start_s;
        let when = if in_progress {
            format!("since {:.3} s", o.start_s)
        } else if truncated {
            format!(
                "from {:.3} s to the end of data at {:.3} s ({:.3} s)",
                o.start_s, end_s, duration_s
            )
        } else {
            format!(
                "from {:.3} s to {:.3} s ({:.3} s)",
                o.start_s, end_s, duration_s
            )
        };
        Event {
            id,
            kind: self.kind,
            description: format!(
                "{}: {what} {when}, peak {:+.3} g at {:.3} s; {lock}",
                self.kind.name(),
                o.peak_n_z,
                o.peak_time_s
            ),
            start_s: o.start_s,
            end_s,
            duration_s,
            peak_n_z: o.peak_n_z,
            peak_time_s: o.peak_time_s,
            limit_g,
            wing_locked: o.wing_locked,
            in_progress,
            truncated,
            samples: o.samples,
        }
    }

    /// Advance by one sample. `beyond`: the sample is beyond the threshold; `back`: the sample
    /// ends an open episode.
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        t_s: f64,
        n_z: f64,
        locked: Option<bool>,
        beyond: bool,
        back: bool,
        min_duration_s: f64,
        next_id: &mut u64,
        closes: &mut Vec<Event>,
        opens: &mut Vec<Event>,
    ) {
        let mut new_id = || {
            let id = *next_id;
            *next_id += 1;
            id
        };
        match self.open.take() {
            None if beyond => {
                let mut o = Open {
                    id: None,
                    start_s: t_s,
                    peak_n_z: n_z,
                    peak_time_s: t_s,
                    wing_locked: locked,
                    samples: 1,
                };
                if min_duration_s <= 0.0 {
                    let id = new_id();
                    o.id = Some(id);
                    opens.push(self.event(&o, id, t_s, true, false));
                }
                self.open = Some(o);
            }
            None => {}
            Some(o) if back => {
                let duration = t_s - o.start_s;
                match o.id {
                    Some(id) => closes.push(self.event(&o, id, t_s, false, false)),
                    None if duration >= min_duration_s => {
                        let id = new_id();
                        opens.push(self.event(&o, id, o.start_s, true, false));
                        closes.push(self.event(&o, id, t_s, false, false));
                    }
                    None => {} // shorter than the minimum duration: dropped
                }
                // A sample that ends one episode can start the next (a jump across zero for
                // CRITICAL, or hysteresis leaving the band on the far side): never here, since
                // `back` and `beyond` exclude each other for one threshold.
            }
            Some(mut o) => {
                o.samples += 1;
                if n_z.abs() > o.peak_n_z.abs() {
                    o.peak_n_z = n_z;
                    o.peak_time_s = t_s;
                }
                o.wing_locked = fold_locked(o.wing_locked, locked);
                if o.id.is_none() && t_s - o.start_s >= min_duration_s {
                    let id = new_id();
                    o.id = Some(id);
                    opens.push(self.event(&o, id, o.start_s, true, false));
                }
                self.open = Some(o);
            }
        }
    }

    fn finish(
        &mut self,
        t_end_s: f64,
        min_duration_s: f64,
        next_id: &mut u64,
        out: &mut Vec<Event>,
    ) {
        if let Some(o) = self.open.take() {
            match o.id {
                Some(id) => out.push(self.event(&o, id, t_end_s, false, true)),
                None if t_end_s - o.start_s >= min_duration_s => {
                    let id = *next_id;
                    *next_id += 1;
                    out.push(self.event(&o, id, o.start_s, true, false));
                    out.push(self.event(&o, id, t_end_s, false, true));
                }
                None => {}
            }
        }
    }
}

/// The streaming monitor. Feed samples in time order with [`LoadMonitor::push`]; call
/// [`LoadMonitor::finish`] at the end of data.
#[derive(Debug, Clone)]
pub struct LoadMonitor {
    limits: Limits,
    filter: Filter,
    /// Warning, limit, ultimate on the positive side; then on the negative side.
    trackers: [Tracker; 6],
    critical: Tracker,
    wing: Option<WingState>,
    airspeed: Option<(f64, f64)>,
    last_t_s: Option<f64>,
    index: u64,
    next_id: u64,
}

impl LoadMonitor {
    /// A monitor with the limits `limits` (validate them first; [`Limits::from_yaml_file`]
    /// does) and the filter `monitor.filter` of the limits.
    #[must_use]
    pub fn new(limits: Limits) -> Self {
        let spec = limits.monitor.filter;
        Self::with_filter(limits, spec)
    }

    /// A monitor with `filter` instead of the limits' `monitor.filter` (the `--filter` option).
    #[must_use]
    pub fn with_filter(mut limits: Limits, filter: FilterSpec) -> Self {
        limits.monitor.filter = filter;
        let t = |kind, threshold| Tracker {
            kind,
            threshold,
            open: None,
        };
        let trackers = [
            t(EventKind::Warning, limits.warning_positive_g()),
            t(
                EventKind::LimitExceeded,
                limits.load_factor.limit_positive_g,
            ),
            t(EventKind::UltimateExceeded, limits.ultimate_positive_g()),
            t(EventKind::Warning, limits.warning_negative_g()),
            t(
                EventKind::LimitExceeded,
                limits.load_factor.limit_negative_g,
            ),
            t(EventKind::UltimateExceeded, limits.ultimate_negative_g()),
        ];
        let critical = t(EventKind::Critical, limits.monitor.carries_load_threshold_g);
        LoadMonitor {
            filter: Filter::new(filter, limits.monitor.filter_max_gap_s),
            limits,
            trackers,
            critical,
            wing: None,
            airspeed: None,
            last_t_s: None,
            index: 0,
            next_id: 1,
        }
    }

    /// The limits in use (with the filter in use in `monitor.filter`).
    #[must_use]
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The wing state as last reported (from `/wing/lock_status`); it applies to the samples
    /// pushed after it. `t_s` \[s\] is the state's time stamp (kept for logs).
    pub fn set_wing_state(&mut self, t_s: f64, state: WingState) {
        if self.wing != Some(state) {
            tracing::debug!(t_s, ?state, "wing state");
        }
        self.wing = Some(state);
    }

    /// The latest airspeed \[m/s EAS\] at `t_s` \[s\] (e.g. from VFR_HUD), attached to later
    /// samples that carry none, while not older than `monitor.airspeed_max_age_s`.
    /// Non-finite values are ignored.
    pub fn set_airspeed(&mut self, t_s: f64, airspeed_mps: f64) {
        if t_s.is_finite() && airspeed_mps.is_finite() {
            self.airspeed = Some((t_s, airspeed_mps));
        }
    }

    /// Time of the last accepted sample \[s\].
    #[must_use]
    pub fn last_time_s(&self) -> Option<f64> {
        self.last_t_s
    }

    /// Evaluates one sample.
    ///
    /// # Errors
    /// [`Error::Sample`] if the time or load factor is not finite, the airspeed is not finite,
    /// or the time is earlier than the previous sample's. The rejected sample changes nothing.
    pub fn push(&mut self, s: LoadSample) -> Result<Evaluation> {
        let index = self.index;
        self.index += 1;
        let bad = |field, reason: String| Error::Sample {
            index,
            t_s: s.t_s,
            field,
            reason,
        };
        if !s.t_s.is_finite() {
            return Err(bad("t_s", "time stamp is not a finite number".into()));
        }
        if !s.n_z_raw.is_finite() {
            return Err(bad(
                "n_z_raw",
                format!("load factor {} is not a finite number", s.n_z_raw),
            ));
        }
        if let Some(v) = s.airspeed_mps
            && !v.is_finite()
        {
            return Err(bad(
                "airspeed_mps",
                format!("airspeed {v} is not a finite number"),
            ));
        }
        if let Some(prev) = self.last_t_s
            && s.t_s < prev
        {
            return Err(bad(
                "t_s",
                format!("time goes backwards: previous sample at {prev} s"),
            ));
        }
        self.last_t_s = Some(s.t_s);

        let n = self.filter.apply(s.t_s, s.n_z_raw);
        let l = &self.limits;
        let m = l.margins(n);
        let status = l.status(n);
        let airspeed_mps = s.airspeed_mps.or_else(|| {
            self.airspeed
                .and_then(|(t, v)| ((s.t_s - t).abs() <= l.monitor.airspeed_max_age_s).then_some(v))
        });
        let locked = self.wing.map(|w| w.all_locked);
        let h = l.monitor.hysteresis_g;
        let min_d = l.monitor.min_duration_s;

        let mut closes = Vec::new();
        let mut opens = Vec::new();
        for tr in &mut self.trackers {
            // Allowing for the float32 rounding of the telemetry (see `THRESHOLD_TOLERANCE`).
            let th = effective_threshold(tr.threshold);
            let (beyond, back) = if th > 0.0 {
                (n > th, n <= th - h)
            } else {
                (n < th, n >= th + h)
            };
            tr.step(
                s.t_s,
                n,
                locked,
                beyond,
                back,
                min_d,
                &mut self.next_id,
                &mut closes,
                &mut opens,
            );
        }
        let unlocked_released = self.wing.is_some_and(|w| w.released && !w.all_locked);
        let carry = effective_threshold(self.critical.threshold);
        self.critical.step(
            s.t_s,
            n,
            locked,
            unlocked_released && n.abs() > carry,
            !unlocked_released || n.abs() <= carry - h,
            min_d,
            &mut self.next_id,
            &mut closes,
            &mut opens,
        );
        for e in closes.iter().chain(opens.iter()) {
            match e.kind {
                EventKind::Warning => tracing::info!(id = e.id, "{}", e.description),
                _ => tracing::warn!(id = e.id, "{}", e.description),
            }
        }
        closes.append(&mut opens);

        Ok(Evaluation {
            t_s: s.t_s,
            n_z: n,
            n_z_raw: s.n_z_raw,
            limit_positive: l.load_factor.limit_positive_g,
            limit_negative: l.load_factor.limit_negative_g,
            ultimate_positive: l.ultimate_positive_g(),
            ultimate_negative: l.ultimate_negative_g(),
            skeleton_stress: m.skeleton_stress_pa,
            skeleton_allowable: l.skeleton_allowable_pa(),
            skin_deflection: m.skin_deflection_m,
            skin_deflection_allowable: l.skin_deflection_allowable_m(),
            margin_of_safety_load: m.load,
            margin_of_safety_skeleton: m.skeleton,
            margin_of_safety_skin: m.skin,
            margin_of_safety: m.min,
            margin_governing: m.governing,
            status,
            wing_locked: locked,
            wing_released: self.wing.map(|w| w.released),
            airspeed_mps,
            events: closes,
        })
    }

    /// Closes every open episode at `t_end_s` \[s\] (the end of data; the last sample's time is
    /// used if `t_end_s` is earlier or not finite) and returns the closing events (`truncated`
    /// true), preceded by the opening of any episode not yet announced (min duration).
    pub fn finish(&mut self, t_end_s: f64) -> Vec<Event> {
        let Some(last) = self.last_t_s else {
            return Vec::new();
        };
        let t_end = if t_end_s.is_finite() {
            t_end_s.max(last)
        } else {
            last
        };
        let min_d = self.limits.monitor.min_duration_s;
        let mut out = Vec::new();
        for tr in self.trackers.iter_mut().rev() {
            tr.finish(t_end, min_d, &mut self.next_id, &mut out);
        }
        self.critical
            .finish(t_end, min_d, &mut self.next_id, &mut out);
        for e in &out {
            tracing::warn!(id = e.id, "{}", e.description);
        }
        out
    }
}

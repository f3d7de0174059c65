//! The monitor and the report together: what the live recorder and the offline report both run,
//! so that the same data gives the same events and figures.

use crate::error::Result;
use crate::filter::FilterSpec;
use crate::limits::Limits;
use crate::monitor::{Evaluation, Event, LoadMonitor, LoadSample, WingState};
use crate::report::LoadReport;

/// A [`LoadMonitor`] feeding a [`LoadReport`].
#[derive(Debug, Clone)]
pub struct LoadAnalysis {
    monitor: LoadMonitor,
    report: LoadReport,
}

impl LoadAnalysis {
    /// With the limits' own `monitor.filter`.
    #[must_use]
    pub fn new(limits: Limits) -> Self {
        let f = limits.monitor.filter;
        Self::with_filter(limits, f)
    }

    /// With `filter` (the `--filter` option) instead of the limits' `monitor.filter`.
    #[must_use]
    pub fn with_filter(limits: Limits, filter: FilterSpec) -> Self {
        let monitor = LoadMonitor::with_filter(limits, filter);
        let report = LoadReport::new(monitor.limits());
        LoadAnalysis { monitor, report }
    }

    /// Evaluates a sample and adds it to the report; the evaluation carries the events to
    /// publish.
    ///
    /// # Errors
    /// As [`LoadMonitor::push`]; a rejected sample is not added to the report.
    pub fn push(&mut self, s: LoadSample) -> Result<Evaluation> {
        let e = self.monitor.push(s)?;
        self.report.add(&e);
        Ok(e)
    }

    /// See [`LoadMonitor::set_wing_state`].
    pub fn set_wing_state(&mut self, t_s: f64, state: WingState) {
        self.monitor.set_wing_state(t_s, state);
    }

    /// See [`LoadMonitor::set_airspeed`].
    pub fn set_airspeed(&mut self, t_s: f64, airspeed_mps: f64) {
        self.monitor.set_airspeed(t_s, airspeed_mps);
    }

    /// Closes the open episodes at `t_end_s` \[s\] (see [`LoadMonitor::finish`]), adds them to the
    /// report and returns them (to publish).
    pub fn finish(&mut self, t_end_s: f64) -> Vec<Event> {
        let ev = self.monitor.finish(t_end_s);
        self.report.add_events(&ev);
        ev
    }

    /// The monitor.
    #[must_use]
    pub fn monitor(&self) -> &LoadMonitor {
        &self.monitor
    }

    /// The report so far.
    #[must_use]
    pub fn report(&self) -> &LoadReport {
        &self.report
    }

    /// The report, consuming the analysis (call [`LoadAnalysis::finish`] first).
    #[must_use]
    pub fn into_report(self) -> LoadReport {
        self.report
    }
}

/// Runs `samples` through a fresh analysis with `limits` (its `monitor.filter`) and returns the
/// finished report: the entry point for cross-crate profile tests (e.g. the simulated UAV's
/// samples). Episodes still open at the end are closed at the last sample.
///
/// # Errors
/// The first sample the monitor rejects (with its index and field).
pub fn analyze<I>(limits: Limits, samples: I) -> Result<LoadReport>
where
    I: IntoIterator<Item = LoadSample>,
{
    let mut a = LoadAnalysis::new(limits);
    for s in samples {
        a.push(s)?;
    }
    let t = a.monitor().last_time_s().unwrap_or(0.0);
    a.finish(t);
    Ok(a.into_report())
}

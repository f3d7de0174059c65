//! Load factor against the structural limits of the morphing wing, overload events and the V-n
//! diagram: no ROS.
//!
//! Used live (the loads node / recorder: one [`LoadAnalysis::push`] per IMU sample, publishing
//! the [`Evaluation`] as `morphwing_msgs/LoadFactor` and its [`Event`]s as
//! `morphwing_msgs/OverloadEvent`) and offline (the report over a bag or tlog: the same calls,
//! then [`LoadReport::to_json`], [`LoadReport::to_markdown`] and the SVG plots), so the same
//! data gives the same events and figures.
//!
//! Units: load factors in g (`g0` = [`G0`] = 9.80665 m/s^2, `n_z = +1` in level flight), SI
//! otherwise (s, Pa, m, m/s, kg). Frames: body FLU (REP-103) unless a function says FRD.
//! Times are seconds on the samples' own clock.
//!
//! ```
//! use morphwing_loads::{LoadAnalysis, LoadSample, Limits, Status};
//! let mut a = LoadAnalysis::new(Limits::paper());
//! let e = a.push(LoadSample { t_s: 0.0, n_z_raw: 2.7, airspeed_mps: Some(18.0) }).unwrap();
//! assert_eq!(e.status, Status::LimitExceeded);
//! assert_eq!(e.events.len(), 2); // WARNING and LIMIT_EXCEEDED episodes start
//! a.push(LoadSample { t_s: 0.1, n_z_raw: 1.0, airspeed_mps: Some(18.0) }).unwrap();
//! let s = a.report().summary();
//! assert_eq!(s.events.len(), 2);
//! assert_eq!(s.events[0].duration_s, 0.1);
//! ```

pub mod accel;
pub mod analysis;
pub mod csv;
pub mod error;
pub mod filter;
pub mod limits;
pub mod monitor;
pub mod plot;
pub mod profile;
pub mod report;
pub mod vn;

pub use accel::{G0, n_z_from_flu, n_z_from_frd, n_z_from_milli_g_frd};
pub use analysis::{LoadAnalysis, analyze};
pub use error::{Error, Origin, Result};
pub use filter::{Filter, FilterSpec};
pub use limits::{
    Aircraft, FsiReference, Limits, LoadFactorLimits, MarginKind, Margins, Materials,
    MonitorSettings, ReportSettings, Status, THRESHOLD_TOLERANCE, beyond, effective_threshold,
};
pub use monitor::{Evaluation, Event, EventKind, LoadMonitor, LoadSample, WingState};
pub use plot::{time_plot_svg, vn_plot_svg};
pub use report::{LoadReport, ReportSummary, Thresholds};
pub use vn::VnDiagram;

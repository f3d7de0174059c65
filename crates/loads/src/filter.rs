//! Optional filtering of the load factor before it is compared with the limits.
//!
//! Spellings (command line `--filter`, YAML `monitor.filter`), case-insensitive:
//!
//! | spelling | filter |
//! |---|---|
//! | `none` (or `raw`) | no filter: the comparison uses the raw load factor |
//! | `lowpass:<f_c>` (or `lp:<f_c>`, optional `hz` suffix) | first-order low-pass, cutoff `f_c` \[Hz\], time constant `tau = 1 / (2 pi f_c)` |
//! | `moving-average:<w>` (or `movavg:<w>`, `mean:<w>`, optional `s` suffix) | time-weighted mean over the last `w` seconds |
//!
//! Both filters work on the samples' own time stamps, so uneven spacing is handled exactly:
//! the input is taken as piecewise linear between samples (first-order hold). The low-pass
//! is the exact solution of `tau y' = x(t) - y` over each interval (not a fixed-step
//! discretisation), so its output does not depend on how the samples are spaced. The
//! moving average integrates the same piecewise-linear signal with the trapezoid rule.
//!
//! A gap longer than `max_gap_s` between two samples (a telemetry drop-out) restarts the
//! filter on the new sample: what the signal did in the gap is unknown, so it is not
//! interpolated across. Two samples with the same time stamp are allowed (the output does
//! not move: no time elapsed).

use std::collections::VecDeque;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::error::Error;

/// Which filter, and its parameter. See the module documentation for the spellings.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum FilterSpec {
    /// No filter: `n_z = n_z_raw`.
    #[default]
    None,
    /// First-order low-pass with cutoff frequency `cutoff_hz` \[Hz\].
    LowPass {
        /// -3 dB cutoff frequency \[Hz\]; time constant `1 / (2 pi cutoff_hz)` \[s\].
        cutoff_hz: f64,
    },
    /// Time-weighted mean over the trailing window `window_s` \[s\].
    MovingAverage {
        /// Window length \[s\].
        window_s: f64,
    },
}

fn parse_positive(spec: &str, what: &str, text: &str, suffixes: &[&str]) -> Result<f64, Error> {
    let mut t = text.trim();
    for s in suffixes {
        if let Some(stripped) = t.strip_suffix(s) {
            t = stripped.trim_end();
            break;
        }
    }
    let v: f64 = t.parse().map_err(|_| Error::FilterSpec {
        spec: spec.to_string(),
        reason: format!("{what} `{text}` is not a number"),
    })?;
    if !v.is_finite() || v <= 0.0 {
        return Err(Error::FilterSpec {
            spec: spec.to_string(),
            reason: format!("{what} must be a positive finite number, got {v}"),
        });
    }
    Ok(v)
}

impl FromStr for FilterSpec {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let lower = s.trim().to_ascii_lowercase();
        let (name, arg) = match lower.split_once(':') {
            Some((n, a)) => (n.trim(), Some(a)),
            None => (lower.as_str(), None),
        };
        match (name, arg) {
            ("none" | "raw", None) => Ok(FilterSpec::None),
            ("none" | "raw", Some(_)) => Err(Error::FilterSpec {
                spec: s.to_string(),
                reason: "`none` takes no parameter".into(),
            }),
            ("lowpass" | "lp" | "low-pass", Some(a)) => Ok(FilterSpec::LowPass {
                cutoff_hz: parse_positive(s, "cutoff frequency [Hz]", a, &["hz"])?,
            }),
            ("moving-average" | "movavg" | "mean", Some(a)) => Ok(FilterSpec::MovingAverage {
                window_s: parse_positive(s, "window [s]", a, &["s"])?,
            }),
            ("lowpass" | "lp" | "low-pass", None) => Err(Error::FilterSpec {
                spec: s.to_string(),
                reason: "give the cutoff frequency in Hz, e.g. `lowpass:5`".into(),
            }),
            ("moving-average" | "movavg" | "mean", None) => Err(Error::FilterSpec {
                spec: s.to_string(),
                reason: "give the window in seconds, e.g. `moving-average:0.2`".into(),
            }),
            _ => Err(Error::FilterSpec {
                spec: s.to_string(),
                reason: "unknown filter; use `none`, `lowpass:<cutoff Hz>` or \
                         `moving-average:<window s>`"
                    .into(),
            }),
        }
    }
}

impl fmt::Display for FilterSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            FilterSpec::None => "none".to_string(),
            FilterSpec::LowPass { cutoff_hz } => format!("lowpass:{cutoff_hz}"),
            FilterSpec::MovingAverage { window_s } => format!("moving-average:{window_s}"),
        };
        f.pad(&s)
    }
}

impl Serialize for FilterSpec {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for FilterSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// A running filter (see the module documentation). Feed samples in time order.
#[derive(Debug, Clone)]
pub struct Filter {
    spec: FilterSpec,
    max_gap_s: f64,
    state: State,
}

#[derive(Debug, Clone)]
enum State {
    None,
    LowPass {
        tau_s: f64,
        last: Option<(f64, f64, f64)>, // (t, x, y)
    },
    MovingAverage {
        window_s: f64,
        points: VecDeque<(f64, f64)>,
        area: f64,
        pushes_since_resum: u32,
    },
}

/// Pushes after which the moving average's running integral is summed afresh, so rounding
/// cannot drift over a long flight.
const RESUM_EVERY: u32 = 1024;

fn trapezoid(a: (f64, f64), b: (f64, f64)) -> f64 {
    0.5 * (a.1 + b.1) * (b.0 - a.0)
}

impl Filter {
    /// A new filter. `max_gap_s` \[s\]: a longer gap between samples restarts the filter.
    #[must_use]
    pub fn new(spec: FilterSpec, max_gap_s: f64) -> Self {
        let state = match spec {
            FilterSpec::None => State::None,
            FilterSpec::LowPass { cutoff_hz } => State::LowPass {
                tau_s: 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz),
                last: None,
            },
            FilterSpec::MovingAverage { window_s } => State::MovingAverage {
                window_s,
                points: VecDeque::new(),
                area: 0.0,
                pushes_since_resum: 0,
            },
        };
        Filter {
            spec,
            max_gap_s,
            state,
        }
    }

    /// The specification this filter was built from.
    #[must_use]
    pub fn spec(&self) -> FilterSpec {
        self.spec
    }

    /// Forget the history: the next sample passes through unchanged.
    pub fn reset(&mut self) {
        *self = Filter::new(self.spec, self.max_gap_s);
    }

    /// Filter one sample `x` taken at `t_s` \[s\]; returns the filtered value (same unit as `x`).
    /// `t_s` must not decrease (the monitor checks it); equal times are allowed.
    pub fn apply(&mut self, t_s: f64, x: f64) -> f64 {
        let max_gap = self.max_gap_s;
        match &mut self.state {
            State::None => x,
            State::LowPass { tau_s, last } => {
                let y = match *last {
                    Some((t0, x0, y0)) if t_s - t0 <= max_gap => {
                        let h = (t_s - t0).max(0.0);
                        let r = h / *tau_s;
                        let e = (-r).exp();
                        // k = (1 - e^-r) / r, -> 1 as r -> 0 (no time elapsed: y unchanged).
                        let k = if r > 0.0 { -(-r).exp_m1() / r } else { 1.0 };
                        // Exact response of tau y' = x - y to x linear from x0 to x over h.
                        x + (y0 - x0) * e - (x - x0) * k
                    }
                    _ => x,
                };
                *last = Some((t_s, x, y));
                y
            }
            State::MovingAverage {
                window_s,
                points,
                area,
                pushes_since_resum,
            } => {
                if let Some(&(tl, _)) = points.back()
                    && t_s - tl > max_gap
                {
                    points.clear();
                    *area = 0.0;
                }
                if let Some(&prev) = points.back() {
                    *area += trapezoid(prev, (t_s, x));
                }
                points.push_back((t_s, x));
                let t_start = t_s - *window_s;
                while points.len() >= 2 && points[1].0 <= t_start {
                    let seg = trapezoid(points[0], points[1]);
                    *area -= seg;
                    points.pop_front();
                }
                *pushes_since_resum += 1;
                if *pushes_since_resum >= RESUM_EVERY {
                    *pushes_since_resum = 0;
                    *area = points
                        .iter()
                        .zip(points.iter().skip(1))
                        .map(|(a, b)| trapezoid(*a, *b))
                        .sum();
                }
                let (t0, x0) = points[0];
                let mut integral = *area;
                let from = if t0 < t_start && points.len() >= 2 {
                    // Cut the first segment at the window start.
                    let (t1, x1) = points[1];
                    let x_cut = x0 + (x1 - x0) * (t_start - t0) / (t1 - t0);
                    integral -= trapezoid((t0, x0), (t_start, x_cut));
                    t_start
                } else {
                    t0
                };
                let span = t_s - from;
                if span > 0.0 { integral / span } else { x }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spellings() {
        assert_eq!("none".parse::<FilterSpec>().unwrap(), FilterSpec::None);
        assert_eq!(" RAW ".parse::<FilterSpec>().unwrap(), FilterSpec::None);
        assert_eq!(
            "lowpass:5".parse::<FilterSpec>().unwrap(),
            FilterSpec::LowPass { cutoff_hz: 5.0 }
        );
        assert_eq!(
            "LP:2.5Hz".parse::<FilterSpec>().unwrap(),
            FilterSpec::LowPass { cutoff_hz: 2.5 }
        );
        assert_eq!(
            "moving-average:0.2s".parse::<FilterSpec>().unwrap(),
            FilterSpec::MovingAverage { window_s: 0.2 }
        );
        for bad in [
            "lowpass",
            "lowpass:0",
            "lowpass:-3",
            "lowpass:abc",
            "median:3",
            "none:1",
        ] {
            let e = bad.parse::<FilterSpec>().unwrap_err();
            assert!(e.to_string().contains(bad), "{e}");
        }
        // Display round-trips.
        for s in ["none", "lowpass:5", "moving-average:0.25"] {
            assert_eq!(s.parse::<FilterSpec>().unwrap().to_string(), s);
        }
    }

    #[test]
    fn none_passes_through() {
        let mut f = Filter::new(FilterSpec::None, 1.0);
        assert_eq!(f.apply(0.0, 1.7), 1.7);
        assert_eq!(f.apply(0.01, -3.2), -3.2);
    }

    /// Step from 0 to 1 between t = -h and t = 0 (the input ramps over that interval, since
    /// samples are joined linearly); afterwards the input is constant at 1. By hand:
    /// y(0) = 1 - (tau/h)(1 - e^{-h/tau}), then y(t) = 1 - (1 - y(0)) e^{-t/tau}.
    #[test]
    fn lowpass_step_response_matches_hand_solution_on_uneven_samples() {
        let fc = 2.0;
        let tau = 1.0 / (2.0 * std::f64::consts::PI * fc);
        let h = 0.01;
        let mut f = Filter::new(FilterSpec::LowPass { cutoff_hz: fc }, 1.0);
        assert_eq!(f.apply(-0.02, 0.0), 0.0);
        assert_eq!(f.apply(-h, 0.0), 0.0);
        let y0 = 1.0 - (tau / h) * (1.0 - (-h / tau).exp());
        assert!((f.apply(0.0, 1.0) - y0).abs() < 1e-14);
        // Uneven spacing afterwards: 3 ms, 17 ms, 40 ms, 1 ms, ...
        let mut t = 0.0;
        for dt in [0.003, 0.017, 0.04, 0.001, 0.1, 0.0, 0.25] {
            t += dt;
            let want = 1.0 - (1.0 - y0) * (-t / tau).exp();
            let got = f.apply(t, 1.0);
            assert!((got - want).abs() < 1e-13, "t {t}: {got} vs {want}");
        }
        // 63.2 % point of a true step is at tau; the ramp delays it by about h/2.
        let mut g = Filter::new(FilterSpec::LowPass { cutoff_hz: fc }, 1.0);
        g.apply(-1e-9, 0.0);
        g.apply(0.0, 1.0);
        let y_tau = g.apply(tau, 1.0);
        assert!((y_tau - (1.0 - (-1.0f64).exp())).abs() < 1e-6, "{y_tau}");
        // A ramp 0 -> 1 over exactly tau ends at 1 - tau/tau (1 - e^-1) = e^-1.
        let mut r = Filter::new(FilterSpec::LowPass { cutoff_hz: fc }, 1.0);
        r.apply(0.0, 0.0);
        assert!((r.apply(tau, 1.0) - (-1.0f64).exp()).abs() < 1e-15);
    }

    #[test]
    fn lowpass_restarts_after_a_gap() {
        let mut f = Filter::new(FilterSpec::LowPass { cutoff_hz: 0.1 }, 0.5);
        f.apply(0.0, 1.0);
        assert!(f.apply(0.1, 3.0) < 1.1);
        // 0.6 s gap > 0.5 s: the new sample passes through.
        assert_eq!(f.apply(0.7, 2.0), 2.0);
    }

    #[test]
    fn moving_average_by_hand() {
        let mut f = Filter::new(FilterSpec::MovingAverage { window_s: 1.0 }, 10.0);
        assert_eq!(f.apply(0.0, 0.0), 0.0);
        // Ramp 0 -> 2 over 1 s: mean over [0, 1] is 1.
        assert!((f.apply(1.0, 2.0) - 1.0).abs() < 1e-15);
        // Constant 2 over [1, 1.5]: window [0.5, 1.5] = ramp 1..2 over 0.5 s (mean 1.5) and
        // 2 over 0.5 s: mean 1.75.
        assert!((f.apply(1.5, 2.0) - 1.75).abs() < 1e-15);
        // Uneven: a sample 0.1 s later, window [0.6, 1.6]: ramp 1.2..2 over 0.4 s (area 0.64),
        // plus 2 over 0.6 s (area 1.2): mean 1.84.
        assert!((f.apply(1.6, 2.0) - 1.84).abs() < 1e-14);
    }

    #[test]
    fn moving_average_long_run_does_not_drift() {
        let mut f = Filter::new(FilterSpec::MovingAverage { window_s: 0.05 }, 1.0);
        let mut y = 0.0;
        for i in 0..200_000u32 {
            let t = f64::from(i) * 0.001;
            y = f.apply(t, 1.0 + (t * 3.0).sin());
        }
        // Mean of 1 + sin(3t) over the last 50 ms, by integration.
        let t1: f64 = 199_999.0 * 0.001;
        let t0 = t1 - 0.05;
        let exact = 1.0 + ((3.0 * t0).cos() - (3.0 * t1).cos()) / (3.0 * 0.05);
        assert!((y - exact).abs() < 1e-6, "{y} vs {exact}");
    }
}

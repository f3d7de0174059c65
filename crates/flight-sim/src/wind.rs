//! Wind: a steady wind plus discrete gusts, in world ENU.

use crate::profile::{Gust, GustShape};
use nalgebra::Vector3;

/// The wind field of a profile.
#[derive(Debug, Clone)]
pub struct WindField {
    steady: Vector3<f64>,
    gusts: Vec<Gust>,
}

impl WindField {
    /// A field with the steady wind `steady` (m/s, ENU, the velocity of the air) and `gusts`.
    pub fn new(steady: Vector3<f64>, gusts: Vec<Gust>) -> Self {
        Self { steady, gusts }
    }

    /// The steady wind, m/s, ENU (what the autopilot's wind estimate converges to).
    pub fn steady(&self) -> Vector3<f64> {
        self.steady
    }

    /// The gust part of the wind at flight time `t` s (time since the flight started), m/s, ENU.
    pub fn gust(&self, t: f64) -> Vector3<f64> {
        let mut w = Vector3::zeros();
        for g in &self.gusts {
            let tau = t - g.start_s;
            if tau < 0.0 || tau > g.duration_s {
                continue;
            }
            let shape = match g.shape {
                // 1 - cosine discrete gust (14 CFR 23.341, CS-23 / CS-VLA gust shape), in time.
                GustShape::OneMinusCosine => {
                    0.5 * (1.0 - (std::f64::consts::TAU * tau / g.duration_s).cos())
                }
            };
            w += Vector3::from(g.amplitude_enu_m_s) * shape;
        }
        w
    }

    /// The whole wind at flight time `t` s, m/s, ENU.
    pub fn total(&self, t: f64) -> Vector3<f64> {
        self.steady + self.gust(t)
    }
}

//! Adaptive Dormand-Prince 5(4) integrator with FSAL, error control and continuous (dense)
//! output.
//!
//! Tableau, error coefficients and the 4th-order continuous extension are those of Hairer,
//! Norsett & Wanner, "Solving Ordinary Differential Equations I" (2nd ed.), section II.5 and
//! II.6, as in their DOPRI5 code. The step-size controller is the plain one of SciPy's `RK45`
//! (safety 0.9, factor limits 0.2 and 10, exponent -1/5) so that the two take comparable steps
//! at the same tolerances.

/// Tolerances and step limits.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tolerances {
    pub rtol: f64,
    pub atol: f64,
    pub max_step: f64,
}

/// Why a step could not be taken.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum StepError {
    /// The step size fell below what double precision can resolve at this t.
    StepSizeUnderflow { h: f64 },
    /// The right-hand side produced NaN or infinity at the initial point.
    NonFinite,
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StepError::StepSizeUnderflow { h } => write!(
                f,
                "step size {h:.3e} s underflows (the equations are stiff or singular here)"
            ),
            StepError::NonFinite => write!(f, "the right-hand side is not finite"),
        }
    }
}

const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

const SAFETY: f64 = 0.9;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;

/// Evaluates a Dormand-Prince continuous extension given its five coefficient vectors (stored
/// one after another in `coeffs`, each of length `out.len()`), at fraction `s` in [0, 1] of the
/// step.
pub(crate) fn dense_eval(coeffs: &[f64], s: f64, out: &mut [f64]) {
    let n = out.len();
    let s1 = 1.0 - s;
    for (i, o) in out.iter_mut().enumerate() {
        let r1 = coeffs[i];
        let r2 = coeffs[n + i];
        let r3 = coeffs[2 * n + i];
        let r4 = coeffs[3 * n + i];
        let r5 = coeffs[4 * n + i];
        *o = r1 + s * (r2 + s1 * (r3 + s * (r4 + s1 * r5)));
    }
}

/// The stepper's state. `f(t, y, dy)` is the right-hand side.
pub(crate) struct Dopri5 {
    n: usize,
    tol: Tolerances,
    /// Time at the end of the last accepted step (the current time).
    pub t: f64,
    /// State at `t`.
    pub y: Vec<f64>,
    /// Time at the start of the last accepted step.
    pub t_old: f64,
    /// State at `t_old`.
    pub y_old: Vec<f64>,
    /// Proposed size of the next step.
    pub h_next: f64,
    /// Size of the last accepted step.
    pub h_last: f64,
    k: [Vec<f64>; 7],
    k1_old: Vec<f64>,
    ytmp: Vec<f64>,
    ynew: Vec<f64>,
    /// Dense-output coefficients of the last accepted step (5 n values).
    pub coeffs: Vec<f64>,
    /// Right-hand-side evaluations so far.
    pub nfev: u64,
    /// Accepted steps so far.
    pub naccept: u64,
    /// Rejected steps so far.
    pub nreject: u64,
}

impl Dopri5 {
    pub fn new<F: FnMut(f64, &[f64], &mut [f64])>(
        f: &mut F,
        t0: f64,
        y0: &[f64],
        tol: Tolerances,
    ) -> Result<Self, StepError> {
        let n = y0.len();
        let z = || vec![0.0; n];
        let mut s = Dopri5 {
            n,
            tol,
            t: t0,
            y: y0.to_vec(),
            t_old: t0,
            y_old: y0.to_vec(),
            h_next: 0.0,
            h_last: 0.0,
            k: [z(), z(), z(), z(), z(), z(), z()],
            k1_old: z(),
            ytmp: z(),
            ynew: z(),
            coeffs: vec![0.0; 5 * n],
            nfev: 0,
            naccept: 0,
            nreject: 0,
        };
        s.reset(f, t0, y0, None)?;
        Ok(s)
    }

    /// Restarts at (t, y) (after an event changed the state). Keeps `h_hint` as the first step
    /// if given, else selects one.
    pub fn reset<F: FnMut(f64, &[f64], &mut [f64])>(
        &mut self,
        f: &mut F,
        t: f64,
        y: &[f64],
        h_hint: Option<f64>,
    ) -> Result<(), StepError> {
        self.t = t;
        self.y.copy_from_slice(y);
        f(t, &self.y, &mut self.k[0]);
        self.nfev += 1;
        if self.k[0].iter().any(|v| !v.is_finite()) {
            return Err(StepError::NonFinite);
        }
        self.h_next = match h_hint {
            Some(h) if h > 0.0 => h.min(self.tol.max_step),
            _ => self.initial_step(f),
        };
        Ok(())
    }

    fn scale(&self, a: f64, b: f64) -> f64 {
        self.tol.atol + self.tol.rtol * a.abs().max(b.abs())
    }

    fn rms(v: impl Iterator<Item = f64>, n: usize) -> f64 {
        (v.map(|x| x * x).sum::<f64>() / n.max(1) as f64).sqrt()
    }

    /// SciPy's / Hairer's starting step heuristic (error-estimator order 4).
    fn initial_step<F: FnMut(f64, &[f64], &mut [f64])>(&mut self, f: &mut F) -> f64 {
        let n = self.n;
        let sc: Vec<f64> = self.y.iter().map(|&v| self.scale(v, v)).collect();
        let d0 = Self::rms(self.y.iter().zip(&sc).map(|(y, s)| y / s), n);
        let d1 = Self::rms(self.k[0].iter().zip(&sc).map(|(y, s)| y / s), n);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        for i in 0..n {
            self.ytmp[i] = self.y[i] + h0 * self.k[0][i];
        }
        f(self.t + h0, &self.ytmp, &mut self.k[1]);
        self.nfev += 1;
        let d2 = Self::rms((0..n).map(|i| (self.k[1][i] - self.k[0][i]) / sc[i]), n) / h0;
        let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(1.0 / 5.0)
        };
        (100.0 * h0).min(h1).min(self.tol.max_step)
    }

    /// Computes the stages of a step of size h from (t_old, y_old) with k[0] = f(t_old, y_old);
    /// leaves the new state in `ynew`, f(t_old + h, ynew) in k[6]; returns the error norm.
    fn attempt<F: FnMut(f64, &[f64], &mut [f64])>(&mut self, f: &mut F, t: f64, h: f64) -> f64 {
        let n = self.n;
        let y = &self.y_old;
        let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
        let yt = &mut self.ytmp;
        for i in 0..n {
            yt[i] = y[i] + h * A21 * k1[i];
        }
        f(t + C2 * h, yt, k2);
        for i in 0..n {
            yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
        }
        f(t + C3 * h, yt, k3);
        for i in 0..n {
            yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        f(t + C4 * h, yt, k4);
        for i in 0..n {
            yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        f(t + C5 * h, yt, k5);
        for i in 0..n {
            yt[i] =
                y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        f(t + h, yt, k6);
        let yn = &mut self.ynew;
        for i in 0..n {
            yn[i] =
                y[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
        }
        f(t + h, yn, k7);
        self.nfev += 6;
        let mut acc = 0.0;
        for i in 0..n {
            let e =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sc = self.tol.atol + self.tol.rtol * y[i].abs().max(yn[i].abs());
            let r = e / sc;
            acc += r * r;
        }
        let err = (acc / n.max(1) as f64).sqrt();
        if err.is_finite() && yn.iter().all(|v| v.is_finite()) {
            err
        } else {
            f64::INFINITY
        }
    }

    fn fill_dense(&mut self, h: f64) {
        let n = self.n;
        let (k1, k3, k4, k5, k6, k7) = (
            &self.k[0], &self.k[2], &self.k[3], &self.k[4], &self.k[5], &self.k[6],
        );
        let c = &mut self.coeffs;
        for i in 0..n {
            let ydiff = self.ynew[i] - self.y_old[i];
            let bspl = h * k1[i] - ydiff;
            c[i] = self.y_old[i];
            c[n + i] = ydiff;
            c[2 * n + i] = bspl;
            c[3 * n + i] = ydiff - h * k7[i] - bspl;
            c[4 * n + i] =
                h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
        }
    }

    /// Takes one accepted step, not going beyond `t_limit`. On return `t_old`/`y_old` is the
    /// step's start, `t`/`y` its end and `coeffs` its continuous extension.
    pub fn step<F: FnMut(f64, &[f64], &mut [f64])>(
        &mut self,
        f: &mut F,
        t_limit: f64,
    ) -> Result<(), StepError> {
        self.t_old = self.t;
        self.y_old.copy_from_slice(&self.y);
        self.k1_old.copy_from_slice(&self.k[0]);
        let t = self.t;
        let mut h = self.h_next.min(self.tol.max_step);
        let mut rejected = false;
        loop {
            let h_min = 10.0 * f64::EPSILON * t.abs().max(1e-3);
            let remaining = t_limit - t;
            let mut clipped = false;
            if h >= remaining {
                h = remaining;
                clipped = true;
            }
            if h < h_min && !clipped {
                return Err(StepError::StepSizeUnderflow { h });
            }
            let err = self.attempt(f, t, h);
            if err < 1.0 {
                let mut factor = if err == 0.0 {
                    MAX_FACTOR
                } else {
                    (SAFETY * err.powf(-0.2)).min(MAX_FACTOR)
                };
                if rejected {
                    factor = factor.min(1.0);
                }
                self.fill_dense(h);
                self.h_last = h;
                if !clipped || factor < 1.0 {
                    self.h_next = h * factor;
                }
                self.t = if clipped { t_limit } else { t + h };
                self.y.copy_from_slice(&self.ynew);
                self.k.swap(0, 6); // FSAL
                self.naccept += 1;
                return Ok(());
            }
            self.nreject += 1;
            rejected = true;
            h *= (SAFETY * err.powf(-0.2)).max(MIN_FACTOR);
            if !h.is_finite() || h <= 0.0 {
                return Err(StepError::StepSizeUnderflow { h });
            }
        }
    }

    /// Replaces the last accepted step by a shorter one from the same start, ending at `t_end`
    /// (t_old < t_end <= t). Used to end a step exactly at an event.
    pub fn restep_to<F: FnMut(f64, &[f64], &mut [f64])>(&mut self, f: &mut F, t_end: f64) {
        let h = t_end - self.t_old;
        self.k[0].copy_from_slice(&self.k1_old);
        let _ = self.attempt(f, self.t_old, h);
        self.fill_dense(h);
        self.h_last = h;
        self.t = t_end;
        self.y.copy_from_slice(&self.ynew);
        self.k.swap(0, 6);
    }

    /// The continuous extension of the last accepted step at time t (t_old <= t <= t).
    pub fn dense(&self, t: f64, out: &mut [f64]) {
        let h = self.t - self.t_old;
        let s = if h > 0.0 { (t - self.t_old) / h } else { 1.0 };
        dense_eval(&self.coeffs, s, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_oscillator(rtol: f64) -> (f64, u64) {
        // y'' = -y, y(0) = 1: y(t) = cos t
        let mut f = |_t: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -y[0];
        };
        let tol = Tolerances {
            rtol,
            atol: rtol * 1e-2,
            max_step: 1.0,
        };
        let mut s = Dopri5::new(&mut f, 0.0, &[1.0, 0.0], tol).unwrap();
        let mut worst: f64 = 0.0;
        let mut out = [0.0; 2];
        while s.t < 10.0 {
            s.step(&mut f, 10.0).unwrap();
            for j in 0..=10 {
                let t = s.t_old + (s.t - s.t_old) * j as f64 / 10.0;
                s.dense(t, &mut out);
                worst = worst.max((out[0] - t.cos()).abs());
            }
        }
        assert_eq!(s.t, 10.0);
        (worst, s.naccept)
    }

    #[test]
    fn harmonic_oscillator_accuracy_and_dense_output() {
        let (e6, n6) = run_oscillator(1e-6);
        let (e10, n10) = run_oscillator(1e-10);
        assert!(e6 < 1e-5, "{e6}");
        assert!(e10 < 1e-9, "{e10}");
        // 5th order: 1e4 tighter tolerance costs about 1e4^(1/5) = 6.3x the steps
        let ratio = n10 as f64 / n6 as f64;
        assert!(ratio > 4.0 && ratio < 9.0, "{n6} {n10}");
    }

    #[test]
    fn restep_ends_exactly() {
        let mut f = |_t: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -y[0];
        };
        let tol = Tolerances {
            rtol: 1e-10,
            atol: 1e-12,
            max_step: 1.0,
        };
        let mut s = Dopri5::new(&mut f, 0.0, &[1.0, 0.0], tol).unwrap();
        s.step(&mut f, 10.0).unwrap();
        let mid = 0.5 * (s.t_old + s.t);
        s.restep_to(&mut f, mid);
        assert_eq!(s.t, mid);
        assert!((s.y[0] - mid.cos()).abs() < 1e-12);
        let mut out = [0.0; 2];
        s.dense(mid, &mut out);
        assert_eq!(out[0], s.y[0]);
    }
}

//! Linear chains M x'' + K x = 0 and their exact modal solution: the reference the integrator
//! is tested against, and the tool behind the paper-chain analysis in [`crate::docs`].

use nalgebra::{DMatrix, DVector, SymmetricEigen};

use crate::error::WingError;

/// A linear, undamped chain M x'' + K x = 0 (M, K symmetric positive definite).
#[derive(Debug, Clone, PartialEq)]
pub struct LinearChain {
    /// Mass matrix (kg, or kg m^2 for angle coordinates).
    pub mass: DMatrix<f64>,
    /// Stiffness matrix (N/m, or N m/rad).
    pub stiffness: DMatrix<f64>,
}

/// Natural frequencies and mass-normalised mode shapes (columns) of a [`LinearChain`].
#[derive(Debug, Clone, PartialEq)]
pub struct Modes {
    /// Natural circular frequencies, rad/s, ascending.
    pub omegas: DVector<f64>,
    /// Mode shapes as columns, normalised so that Phi^T M Phi = I.
    pub shapes: DMatrix<f64>,
}

/// The exact free response x(t) = sum_k Phi_k (a_k cos w_k t + b_k sin w_k t).
#[derive(Debug, Clone, PartialEq)]
pub struct FreeResponse {
    modes: Modes,
    a: DVector<f64>,
    b: DVector<f64>,
}

impl LinearChain {
    /// The paper's chain of `n` spring-sliders (eq. (28)): M_ij = m (n - max(i, j)) with index 0
    /// at the root, K = k I.
    pub fn paper(n: usize, mass_kg: f64, stiffness_n_per_m: f64) -> Self {
        LinearChain {
            mass: DMatrix::from_fn(n, n, |i, j| mass_kg * (n - i.max(j)) as f64),
            stiffness: DMatrix::identity(n, n) * stiffness_n_per_m,
        }
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.mass.nrows()
    }

    /// Natural frequencies and modes, from the Cholesky factor L of M: the eigenvectors u of
    /// L^-1 K L^-T give Phi = L^-T u.
    pub fn modes(&self) -> Result<Modes, WingError> {
        let n = self.dof();
        if self.mass.ncols() != n || self.stiffness.shape() != (n, n) {
            return Err(WingError::InvalidRequest {
                field: "chain",
                message: "M and K must be square and of the same size".into(),
            });
        }
        let chol = self
            .mass
            .clone()
            .cholesky()
            .ok_or_else(|| WingError::InvalidRequest {
                field: "chain.mass",
                message: "mass matrix is not positive definite".into(),
            })?;
        let l = chol.l();
        let linv = l
            .clone()
            .try_inverse()
            .ok_or_else(|| WingError::InvalidRequest {
                field: "chain.mass",
                message: "mass matrix is singular".into(),
            })?;
        let a = &linv * &self.stiffness * linv.transpose();
        let a = (&a + a.transpose()) * 0.5;
        let eig = SymmetricEigen::new(a);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let mut omegas = DVector::zeros(n);
        let mut shapes = DMatrix::zeros(n, n);
        let lt_inv = linv.transpose();
        for (k, &i) in order.iter().enumerate() {
            let lam = eig.eigenvalues[i];
            if lam.is_nan() || lam <= 0.0 {
                return Err(WingError::InvalidRequest {
                    field: "chain.stiffness",
                    message: format!(
                        "stiffness matrix is not positive definite (eigenvalue {lam})"
                    ),
                });
            }
            omegas[k] = lam.sqrt();
            shapes.set_column(k, &(&lt_inv * eig.eigenvectors.column(i)));
        }
        Ok(Modes { omegas, shapes })
    }

    /// The exact free response from x(0) = x0, x'(0) = v0.
    pub fn free_response(&self, x0: &[f64], v0: &[f64]) -> Result<FreeResponse, WingError> {
        let modes = self.modes()?;
        let x0 = DVector::from_column_slice(x0);
        let v0 = DVector::from_column_slice(v0);
        // modal coordinates: eta = Phi^T M x
        let pm = modes.shapes.transpose() * &self.mass;
        let a = &pm * x0;
        let b = (&pm * v0).component_div(&modes.omegas);
        Ok(FreeResponse { modes, a, b })
    }
}

impl FreeResponse {
    /// Displacements x(t).
    pub fn displacement(&self, t: f64) -> DVector<f64> {
        let c = DVector::from_fn(self.a.len(), |k, _| {
            let w = self.modes.omegas[k];
            self.a[k] * (w * t).cos() + self.b[k] * (w * t).sin()
        });
        &self.modes.shapes * c
    }

    /// Velocities x'(t).
    pub fn velocity(&self, t: f64) -> DVector<f64> {
        let c = DVector::from_fn(self.a.len(), |k, _| {
            let w = self.modes.omegas[k];
            w * (-self.a[k] * (w * t).sin() + self.b[k] * (w * t).cos())
        });
        &self.modes.shapes * c
    }

    /// The natural frequencies, rad/s.
    pub fn omegas(&self) -> &DVector<f64> {
        &self.modes.omegas
    }

    /// First time in (0, t_max] at which coordinate `i` changes sign, to ~1e-15 s: a scan at
    /// 1/256 of the shortest period, then bisection.
    pub fn first_zero(&self, i: usize, t_max: f64) -> Option<f64> {
        let w_max = self.modes.omegas.iter().fold(0.0_f64, |a, &w| a.max(w));
        let dt = 2.0 * std::f64::consts::PI / w_max.max(1e-12) / 256.0;
        let f = |t: f64| self.displacement(t)[i];
        let f0 = f(0.0);
        let mut prev = (0.0, f0);
        let mut t = dt;
        while t <= t_max + dt {
            let ft = f(t);
            if ft == 0.0 {
                return Some(t);
            }
            if ft.signum() != prev.1.signum() && prev.1 != 0.0 {
                let (mut a, mut b) = (prev.0, t);
                let fa = prev.1;
                for _ in 0..200 {
                    let m = 0.5 * (a + b);
                    if m <= a || m >= b {
                        break;
                    }
                    let fm = f(m);
                    if fm.signum() == fa.signum() {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                return Some(0.5 * (a + b));
            }
            prev = (t, ft);
            t += dt;
        }
        None
    }
}

/// The paper-chain first-equilibrium times of the free system (no locks), root first, for `n`
/// sliders released from rest with equal compressions and k/m = (pi / (2 t1))^2, s.
pub fn paper_chain_free_times(n: usize, single_unit_time_s: f64) -> Result<Vec<f64>, WingError> {
    let omega = std::f64::consts::PI / (2.0 * single_unit_time_s);
    let chain = LinearChain::paper(n, 1.0, omega * omega);
    let resp = chain.free_response(&vec![-1.0; n], &vec![0.0; n])?;
    (0..n)
        .map(|i| {
            resp.first_zero(i, 100.0 * single_unit_time_s * n as f64)
                .ok_or_else(|| WingError::InvalidRequest {
                    field: "chain",
                    message: format!("slider {} never reaches equilibrium", i + 1),
                })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_slider_quarter_period() {
        let t = paper_chain_free_times(1, 0.157).unwrap();
        assert!((t[0] - 0.157).abs() < 1e-12);
    }

    #[test]
    fn two_slider_frequencies_closed_form() {
        // M = m [[2,1],[1,1]], K = k I: w^2 = (k/m) (3 -+ sqrt 5) / 2
        let c = LinearChain::paper(2, 1.0, 1.0);
        let m = c.modes().unwrap();
        let s5 = 5.0_f64.sqrt();
        assert!((m.omegas[0] - ((3.0 - s5) / 2.0).sqrt()).abs() < 1e-14);
        assert!((m.omegas[1] - ((3.0 + s5) / 2.0).sqrt()).abs() < 1e-14);
        // response satisfies the initial conditions
        let r = c.free_response(&[-1.0, -1.0], &[0.0, 0.0]).unwrap();
        let x = r.displacement(0.0);
        assert!((x[0] + 1.0).abs() < 1e-14 && (x[1] + 1.0).abs() < 1e-14);
        assert!(r.velocity(0.0).norm() < 1e-14);
    }
}

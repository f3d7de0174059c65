//! The three deployment models and their equations of motion.
//!
//! Every model is a conservative Lagrangian system in generalised coordinates q (one per unit,
//! index 0 = root unit), written as M(q) q'' = Q(q, q') with M the mass matrix and
//! Q = -(velocity-product terms) - dV/dq. Locks and the fold stop are constraints applied on top
//! of it by [`crate::sim`]. The derivations are in [`crate::docs`].
//!
//! Coordinates: `nonlinear` and `coupled` use the rod angle theta (rad, pi/2 folded, 0
//! expanded); `paper-chain` uses xi = -x, the compression of each spring-slider from its
//! equilibrium (m, so that, like theta, it is positive before deployment and 0 at equilibrium).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::error::WingError;
use crate::params::WingParams;

/// Which deployment model to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    /// The paper's n-unit spring-slider chain, eq. (27)-(33): linear, k/m fixed by the
    /// single-unit time (paper 3.2).
    #[value(name = "paper-chain")]
    PaperChain,
    /// The paper's single-unit nonlinear model, eq. (16)-(26) (sign of eq. (26) corrected);
    /// with n > 1 units, n identical units each on a fixed inboard rib (no coupling).
    #[value(name = "nonlinear")]
    Nonlinear,
    /// n nonlinear units in series, each carried on the moving rib of the unit inboard of it.
    #[value(name = "coupled")]
    Coupled,
}

impl Model {
    /// All models, in CLI order.
    pub const ALL: [Model; 3] = [Model::PaperChain, Model::Nonlinear, Model::Coupled];

    /// The CLI spelling (`paper-chain`, `nonlinear`, `coupled`).
    pub fn as_str(&self) -> &'static str {
        match self {
            Model::PaperChain => "paper-chain",
            Model::Nonlinear => "nonlinear",
            Model::Coupled => "coupled",
        }
    }
}

impl fmt::Display for Model {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Model {
    type Err = WingError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Model::ALL
            .into_iter()
            .find(|m| m.as_str() == s)
            .ok_or_else(|| WingError::InvalidRequest {
                field: "model",
                message: format!("unknown model `{s}`; expected paper-chain, nonlinear or coupled"),
            })
    }
}

/// The paper's spring-slider chain (paper 3.2, eq. (28)): n sliders of mass m in series from
/// the fixed root, spring k each. With q_i = xi_i (compression of spring i, m),
/// T = (m/2) sum_i (sum_{j<=i} xi_j')^2 and V = (k/2) sum_i xi_i^2, so
/// M_ij = m (n - max(i, j)) (0-based, root first) and Q = -k xi.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperChain {
    /// Number of sliders.
    pub n: usize,
    /// Equivalent mass of one slider, kg.
    pub mass_kg: f64,
    /// Equivalent stiffness of one spring, N/m.
    pub stiffness_n_per_m: f64,
    /// Compression at release, m (the unit stroke scaled by release angle / (pi/2)).
    pub initial_compression_m: f64,
    /// Compression that corresponds to theta = pi/2 in the angle mapping (the stroke), m.
    pub stroke_m: f64,
}

impl PaperChain {
    /// The chain for `n` units from the parameters: k/m = (pi / (2 t1))^2 with t1 the
    /// single-unit time (paper 3.2), m given or energy-equivalent to the nonlinear unit.
    pub fn new(p: &WingParams, n: usize) -> Self {
        let t1 = p.paper_chain.single_unit_time_s;
        let omega = std::f64::consts::PI / (2.0 * t1); // a quarter period is t1 (paper 3.2)
        let stroke = p.geometry.rib_spacing_expanded_m - p.geometry.rib_spacing_folded_m;
        let theta0 = p.geometry.release_angle_rad;
        let mass = p.paper_chain.equivalent_mass_kg.unwrap_or_else(|| {
            // (k/2) stroke^2 = K (pi/2)^2, i.e. the slider's energy at full compression equals
            // the single unit's (eq. (23)) at full fold; k = m omega^2.
            let big_k = p.potential_coefficient_n_m_per_rad();
            let half_pi = std::f64::consts::FRAC_PI_2;
            2.0 * big_k * half_pi * half_pi / (omega * omega * stroke * stroke)
        });
        PaperChain {
            n,
            mass_kg: mass,
            stiffness_n_per_m: mass * omega * omega,
            initial_compression_m: stroke * theta0 / std::f64::consts::FRAC_PI_2,
            stroke_m: stroke,
        }
    }

    /// The chain as a [`crate::linear::LinearChain`] (coordinates x_i, m).
    pub fn linear_chain(&self) -> crate::linear::LinearChain {
        crate::linear::LinearChain::paper(self.n, self.mass_kg, self.stiffness_n_per_m)
    }

    /// The (constant) mass matrix, row-major n x n, kg.
    pub fn mass_matrix(&self) -> Vec<f64> {
        let n = self.n;
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                m[i * n + j] = self.mass_kg * (n - i.max(j)) as f64;
            }
        }
        m
    }
}

/// The paper's single-unit model (paper 3.1), replicated for n independent units:
/// T = A(theta) theta'^2 with A = [(2 m1 + 3 m2) sin^2 theta + m2] l^2 (eq. (16)),
/// V = K theta^2 with K = 3 k1 + 7 k s (eq. (23)); Lagrange's equation gives
/// theta'' = -[2 K theta + (2 m1 + 3 m2) l^2 sin(2 theta) theta'^2] / (2 A)
/// (eq. (26) with the sign of its right-hand side corrected).
#[derive(Debug, Clone, PartialEq)]
pub struct Nonlinear {
    /// Number of (independent) units.
    pub n: usize,
    /// Moving rib mass m1, kg.
    pub m1: f64,
    /// Rod mass m2, kg.
    pub m2: f64,
    /// Rod length l, m.
    pub l: f64,
    /// Potential coefficient K = 3 k1 + 7 k s, N m/rad.
    pub k: f64,
}

impl Nonlinear {
    /// The model from the parameters.
    pub fn new(p: &WingParams, n: usize) -> Self {
        Nonlinear {
            n,
            m1: p.unit.moving_rib_mass_kg,
            m2: p.unit.rod_mass_kg,
            l: p.rod_length_m(),
            k: p.potential_coefficient_n_m_per_rad(),
        }
    }

    /// A(theta) of eq. (16), kg m^2 (T = A theta'^2).
    pub fn inertia(&self, theta: f64) -> f64 {
        let s = theta.sin();
        ((2.0 * self.m1 + 3.0 * self.m2) * s * s + self.m2) * self.l * self.l
    }

    /// theta'' of one unit, rad/s^2 (corrected eq. (26)).
    pub fn acceleration(&self, theta: f64, rate: f64) -> f64 {
        let a = 2.0 * self.m1 + 3.0 * self.m2;
        let l2 = self.l * self.l;
        let s = theta.sin();
        -(2.0 * self.k * theta + a * l2 * (2.0 * theta).sin() * rate * rate)
            / (2.0 * l2 * (a * s * s + self.m2))
    }
}

/// n nonlinear units in series. Unit i's inboard rib is unit i-1's moving rib (the root unit's
/// is fixed); its rods and moving rib move with that rib plus their own motion. With
/// g_i = -2 l sin(theta_i) (d(rib spacing)/d(theta_i), eq. (11)),
/// T = (1/2) s'^T C s' + (1/2) sum_i h(theta_i) theta_i'^2, s_i' = g_i theta_i',
/// where C is a constant matrix (spanwise mass coupling, kg) and
/// h(theta) = m2 l^2 (3 cos^2 theta + 1) / 2 the rods' lateral and rotational inertia (kg m^2);
/// so M = G C G + diag(h), and Lagrange's equations give
/// M theta'' = -[G C w + (1/2) h'(theta) theta'^2 + 2 K theta], w_j = g'_j theta_j'^2.
/// The derivation is in [`crate::docs`].
#[derive(Debug, Clone, PartialEq)]
pub struct Coupled {
    /// Number of units.
    pub n: usize,
    /// Moving rib mass m1, kg.
    pub m1: f64,
    /// Rod mass m2, kg.
    pub m2: f64,
    /// Rod length l, m.
    pub l: f64,
    /// Potential coefficient K = 3 k1 + 7 k s, N m/rad.
    pub k: f64,
    /// The spanwise coupling matrix C, row-major n x n, kg.
    pub c: Vec<f64>,
}

impl Coupled {
    /// The model from the parameters.
    pub fn new(p: &WingParams, n: usize) -> Self {
        Self::from_parts(
            n,
            p.unit.moving_rib_mass_kg,
            p.unit.rod_mass_kg,
            p.rod_length_m(),
            p.potential_coefficient_n_m_per_rad(),
        )
    }

    /// The model from its physical constants (masses kg, rod length m, K N m/rad).
    pub fn from_parts(n: usize, m1: f64, m2: f64, l: f64, k: f64) -> Self {
        // Bodies of unit i and the coefficients c_j of their spanwise velocity
        // u = sum_j c_j s_j' (s_j = rib spacing of unit j):
        //   moving rib (m1):      c_j = 1 for j <= i
        //   3 inboard rods (m2):  c_j = 1 for j < i, 1/4 for j = i (centre at (l/2) cos theta)
        //   3 outboard rods (m2): c_j = 1 for j < i, 3/4 for j = i (centre at (3l/2) cos theta)
        let mut c = vec![0.0; n * n];
        let mut coef = vec![0.0; n];
        for i in 0..n {
            for (mass, own) in [(m1, 1.0), (3.0 * m2, 0.25), (3.0 * m2, 0.75)] {
                coef.iter_mut().enumerate().for_each(|(j, v)| {
                    *v = match j.cmp(&i) {
                        std::cmp::Ordering::Less => 1.0,
                        std::cmp::Ordering::Equal => own,
                        std::cmp::Ordering::Greater => 0.0,
                    }
                });
                for a in 0..=i {
                    for b in 0..=i {
                        c[a * n + b] += mass * coef[a] * coef[b];
                    }
                }
            }
        }
        Coupled { n, m1, m2, l, k, c }
    }

    /// The linearisation about the expanded equilibrium (theta = 0): M(0) = diag(h(0)) =
    /// diag(2 m2 l^2) and stiffness d^2V/dtheta^2 = 2 K I. Because the rib spacing is stationary
    /// at theta = 0 (g = 0), the units decouple: see [`crate::docs`].
    pub fn linearized(&self) -> crate::linear::LinearChain {
        let mut m = vec![0.0; self.n * self.n];
        self.mass_matrix_into(&vec![0.0; self.n], &mut m);
        crate::linear::LinearChain {
            mass: nalgebra::DMatrix::from_row_slice(self.n, self.n, &m),
            stiffness: nalgebra::DMatrix::identity(self.n, self.n) * (2.0 * self.k),
        }
    }

    /// h(theta) = m2 l^2 (3 cos^2 theta + 1) / 2, kg m^2.
    pub fn h(&self, theta: f64) -> f64 {
        let c = theta.cos();
        0.5 * self.m2 * self.l * self.l * (3.0 * c * c + 1.0)
    }

    /// The mass matrix M(theta), row-major n x n, kg m^2.
    pub fn mass_matrix_into(&self, theta: &[f64], out: &mut [f64]) {
        let n = self.n;
        for j in 0..n {
            let gj = -2.0 * self.l * theta[j].sin();
            for k in 0..n {
                let gk = -2.0 * self.l * theta[k].sin();
                out[j * n + k] = gj * self.c[j * n + k] * gk;
            }
            out[j * n + j] += self.h(theta[j]);
        }
    }
}

/// The model being integrated, with its constants.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Dynamics {
    PaperChain(PaperChain),
    Nonlinear(Nonlinear),
    Coupled(Coupled),
}

/// Scratch space for the right-hand side.
#[derive(Debug, Clone)]
pub(crate) struct Workspace {
    pub mass: Vec<f64>,
    pub forces: Vec<f64>,
    pub rhs: Vec<f64>,
    pub chol: Vec<f64>,
    pub tmp: Vec<f64>,
}

impl Workspace {
    pub fn new(n: usize) -> Self {
        Workspace {
            mass: vec![0.0; n * n],
            forces: vec![0.0; n],
            rhs: vec![0.0; n],
            chol: vec![0.0; n * n],
            tmp: vec![0.0; n],
        }
    }
}

impl Dynamics {
    pub fn new(p: &WingParams, model: Model, n: usize) -> Self {
        match model {
            Model::PaperChain => Dynamics::PaperChain(PaperChain::new(p, n)),
            Model::Nonlinear => Dynamics::Nonlinear(Nonlinear::new(p, n)),
            Model::Coupled => Dynamics::Coupled(Coupled::new(p, n)),
        }
    }

    pub fn n(&self) -> usize {
        match self {
            Dynamics::PaperChain(m) => m.n,
            Dynamics::Nonlinear(m) => m.n,
            Dynamics::Coupled(m) => m.n,
        }
    }

    /// Coordinate of every unit at release.
    pub fn initial_coordinate(&self, p: &WingParams) -> f64 {
        match self {
            Dynamics::PaperChain(m) => m.initial_compression_m,
            _ => p.geometry.release_angle_rad,
        }
    }

    /// Coordinate of the fold stop, if this model has one.
    pub fn fold_stop(&self, p: &WingParams) -> Option<f64> {
        match self {
            Dynamics::PaperChain(_) => None,
            _ if p.simulation.fold_stop => Some(std::f64::consts::FRAC_PI_2),
            _ => None,
        }
    }

    /// Mass matrix M(q), row-major.
    pub fn mass_matrix(&self, q: &[f64], out: &mut [f64]) {
        match self {
            Dynamics::PaperChain(m) => {
                let n = m.n;
                for i in 0..n {
                    for j in 0..n {
                        out[i * n + j] = m.mass_kg * (n - i.max(j)) as f64;
                    }
                }
            }
            Dynamics::Nonlinear(m) => {
                let n = m.n;
                out.iter_mut().for_each(|v| *v = 0.0);
                for i in 0..n {
                    out[i * n + i] = 2.0 * m.inertia(q[i]);
                }
            }
            Dynamics::Coupled(m) => m.mass_matrix_into(q, out),
        }
    }

    /// Generalised forces Q(q, q') without constraint forces.
    pub fn forces(&self, q: &[f64], v: &[f64], out: &mut [f64], tmp: &mut [f64]) {
        match self {
            Dynamics::PaperChain(m) => {
                for i in 0..m.n {
                    out[i] = -m.stiffness_n_per_m * q[i];
                }
            }
            Dynamics::Nonlinear(m) => {
                let a = 2.0 * m.m1 + 3.0 * m.m2;
                let l2 = m.l * m.l;
                for i in 0..m.n {
                    out[i] = -(2.0 * m.k * q[i] + a * l2 * (2.0 * q[i]).sin() * v[i] * v[i]);
                }
            }
            Dynamics::Coupled(m) => {
                let n = m.n;
                let l = m.l;
                // w_j = g'_j v_j^2
                for j in 0..n {
                    tmp[j] = -2.0 * l * q[j].cos() * v[j] * v[j];
                }
                for k in 0..n {
                    let cw: f64 = (0..n).map(|j| m.c[k * n + j] * tmp[j]).sum();
                    let g = -2.0 * l * q[k].sin();
                    let dh = -1.5 * m.m2 * l * l * (2.0 * q[k]).sin();
                    out[k] = -(g * cw + 0.5 * dh * v[k] * v[k] + 2.0 * m.k * q[k]);
                }
            }
        }
    }

    /// Potential energy, J.
    pub fn potential(&self, q: &[f64]) -> f64 {
        match self {
            Dynamics::PaperChain(m) => {
                0.5 * m.stiffness_n_per_m * q.iter().map(|x| x * x).sum::<f64>()
            }
            Dynamics::Nonlinear(m) => m.k * q.iter().map(|x| x * x).sum::<f64>(),
            Dynamics::Coupled(m) => m.k * q.iter().map(|x| x * x).sum::<f64>(),
        }
    }

    /// Kinetic energy, J.
    pub fn kinetic(&self, q: &[f64], v: &[f64], ws: &mut Workspace) -> f64 {
        let n = self.n();
        self.mass_matrix(q, &mut ws.mass);
        let mut t = 0.0;
        for i in 0..n {
            for j in 0..n {
                t += v[i] * ws.mass[i * n + j] * v[j];
            }
        }
        0.5 * t
    }

    /// Accelerations with the DOFs in `fixed` held (acceleration 0); `free` lists the others.
    /// Returns false if the mass matrix is not positive definite there.
    pub fn accelerations(
        &self,
        q: &[f64],
        v: &[f64],
        free: &[usize],
        acc: &mut [f64],
        ws: &mut Workspace,
    ) -> bool {
        acc.iter_mut().for_each(|a| *a = 0.0);
        if let Dynamics::Nonlinear(m) = self {
            for &i in free {
                acc[i] = m.acceleration(q[i], v[i]);
            }
            return true;
        }
        self.forces(q, v, &mut ws.forces, &mut ws.tmp);
        self.mass_matrix(q, &mut ws.mass);
        let n = self.n();
        let m = free.len();
        for (k, &i) in free.iter().enumerate() {
            ws.rhs[k] = ws.forces[i];
        }
        if !crate::linalg::chol_solve_sub(&ws.mass, n, free, &mut ws.rhs[..m], &mut ws.chol) {
            return false;
        }
        for (k, &i) in free.iter().enumerate() {
            acc[i] = ws.rhs[k];
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_state(n: usize) -> (Vec<f64>, Vec<f64>) {
        let q: Vec<f64> = (0..n).map(|i| 0.3 + 0.25 * i as f64).collect();
        let v: Vec<f64> = (0..n).map(|i| -2.0 + 1.3 * i as f64).collect();
        (q, v)
    }

    /// The coupled kinetic energy from the positions of every body, independently of the
    /// C/G/H factorisation: spanwise positions summed rib by rib, lateral rod-centre offsets
    /// (l/2) sin(theta), and rod rotation.
    fn body_kinetic(m: &Coupled, q: &[f64], v: &[f64]) -> f64 {
        let l = m.l;
        let mut t = 0.0;
        let mut u_in = 0.0; // spanwise velocity of unit i's inboard rib
        for i in 0..m.n {
            let ds = -2.0 * l * q[i].sin() * v[i];
            let rib = u_in + ds;
            let rod1 = u_in - 0.5 * l * q[i].sin() * v[i];
            let rod2 = u_in - 1.5 * l * q[i].sin() * v[i];
            let lat = 0.5 * l * q[i].cos() * v[i];
            t += 0.5 * m.m1 * rib * rib;
            t += 3.0 * 0.5 * m.m2 * (rod1 * rod1 + lat * lat + rod2 * rod2 + lat * lat);
            t += 6.0 * 0.5 * (m.m2 * l * l / 12.0) * v[i] * v[i];
            u_in = rib;
        }
        t
    }

    #[test]
    fn coupled_mass_matrix_matches_body_kinematics() {
        let p = WingParams::default();
        for n in [1, 2, 5] {
            let dynm = Dynamics::new(&p, Model::Coupled, n);
            let Dynamics::Coupled(m) = &dynm else {
                unreachable!()
            };
            let (q, v) = sample_state(n);
            let mut ws = Workspace::new(n);
            let t1 = dynm.kinetic(&q, &v, &mut ws);
            let t2 = body_kinetic(m, &q, &v);
            assert!(
                (t1 - t2).abs() < 1e-14 * t2.abs().max(1e-30),
                "n={n}: {t1} vs {t2}"
            );
        }
    }

    #[test]
    fn one_unit_kinetic_energy_is_eq16() {
        let p = WingParams::default();
        let c = Coupled::new(&p, 1);
        let nl = Nonlinear::new(&p, 1);
        for th in [0.0, 0.4, 1.0, std::f64::consts::FRAC_PI_2] {
            let mut m = [0.0];
            c.mass_matrix_into(&[th], &mut m);
            assert!((0.5 * m[0] - nl.inertia(th)).abs() < 1e-18, "{th}");
        }
    }

    /// Lagrange's equations by finite differences of T and V must give the same generalised
    /// forces as the closed form (checks the velocity-product terms of every model).
    #[test]
    fn forces_match_numerical_lagrange_equations() {
        let p = WingParams::default();
        for model in Model::ALL {
            for n in [1, 3] {
                let d = Dynamics::new(&p, model, n);
                let (q, v) = sample_state(n);
                let mut ws = Workspace::new(n);
                let mut f = vec![0.0; n];
                let mut tmp = vec![0.0; n];
                d.forces(&q, &v, &mut f, &mut tmp);
                // Q_k = dT/dq_k - dV/dq_k - (dM/dt v)_k  with dM/dt = sum_j dM/dq_j v_j
                let h = 1e-6;
                let mut mp = vec![0.0; n * n];
                let mut mm = vec![0.0; n * n];
                for k in 0..n {
                    let mut qp = q.clone();
                    let mut qm = q.clone();
                    qp[k] += h;
                    qm[k] -= h;
                    let dt =
                        (d.kinetic(&qp, &v, &mut ws) - d.kinetic(&qm, &v, &mut ws)) / (2.0 * h);
                    let dv = (d.potential(&qp) - d.potential(&qm)) / (2.0 * h);
                    // (dM/dt v)_k
                    let mut mdot_v = 0.0;
                    for j in 0..n {
                        let mut qp = q.clone();
                        let mut qm = q.clone();
                        qp[j] += h;
                        qm[j] -= h;
                        d.mass_matrix(&qp, &mut mp);
                        d.mass_matrix(&qm, &mut mm);
                        for i in 0..n {
                            mdot_v += (mp[k * n + i] - mm[k * n + i]) / (2.0 * h) * v[j] * v[i];
                        }
                    }
                    let q_num = dt - dv - mdot_v;
                    let scale = f.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
                    assert!(
                        (q_num - f[k]).abs() < 1e-6 * scale,
                        "{model} n={n} k={k}: {q_num} vs {}",
                        f[k]
                    );
                }
            }
        }
    }

    #[test]
    fn coupled_with_massless_rods_is_the_chain_in_spacing_coordinates() {
        // m2 = 0: T = (m1/2) sum_i (sum_{j<=i} s_j')^2, the paper's eq. (28) with x_i the rib
        // spacing; so C must be m1 (n - max(i,j)).
        let n = 4;
        let c = Coupled::from_parts(n, 0.01, 0.0, 0.039, 1.0);
        for i in 0..n {
            for j in 0..n {
                assert!((c.c[i * n + j] - 0.01 * (n - i.max(j)) as f64).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn model_names_round_trip() {
        for m in Model::ALL {
            assert_eq!(m.to_string().parse::<Model>().unwrap(), m);
        }
        assert!("linear".parse::<Model>().is_err());
    }
}

//! The V-n diagram: manoeuvring envelope and gust lines (14 CFR 23.333/23.335/23.337/23.341;
//! ../shared/reference/structural-loads.md). Speeds are equivalent airspeeds \[m/s\], load
//! factors in g.
//!
//! - Stall lines `n = (V / V_S1)^2` and `n = -(V / V_S,inv)^2`, `V_S = sqrt(2 W / (rho S C_L))`.
//! - Positive limit from `V_A = V_S1 sqrt(n_lim,pos)` to `V_D`; negative limit from where the
//!   negative stall line reaches it (`V_G`) to `V_C`, then linear to 0 at `V_D` (normal category).
//! - Gust lines (Pratt, NACA TN 2964): `n = 1 +/- K_g U_de V a rho / (2 W / S)`,
//!   `K_g = 0.88 mu / (5.3 + mu)`, `mu = 2 (W / S) / (rho c a g0)`.

use serde::{Deserialize, Serialize};

use crate::accel::G0;
use crate::limits::{Aircraft, LoadFactorLimits};

/// Stall speed \[m/s EAS\] at lift coefficient `cl` (its magnitude) in 1 g flight.
#[must_use]
pub fn stall_speed_mps(a: &Aircraft, cl: f64) -> f64 {
    let w = a.mass_kg * G0;
    (2.0 * w / (a.air_density_kgpm3 * a.wing_area_m2 * cl.abs())).sqrt()
}

/// The characteristic speeds and load factors of the V-n diagram.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VnDiagram {
    /// Weight \[N\].
    pub weight_n: f64,
    /// Wing loading W/S \[Pa\].
    pub wing_loading_pa: f64,
    /// 1 g stall speed at C_L,max \[m/s EAS\].
    pub v_s1_mps: f64,
    /// 1 g inverted stall speed at C_L,min \[m/s EAS\].
    pub v_s_inv_mps: f64,
    /// Manoeuvring speed V_A = V_S1 sqrt(n_lim,pos) \[m/s EAS\].
    pub v_a_mps: f64,
    /// Speed where the negative stall line meets the negative limit, V_S,inv sqrt(-n_lim,neg)
    /// \[m/s EAS\].
    pub v_g_mps: f64,
    /// Design cruise speed \[m/s EAS\].
    pub v_c_mps: f64,
    /// Design dive speed \[m/s EAS\].
    pub v_d_mps: f64,
    /// Positive limit load factor \[g\].
    pub limit_positive_g: f64,
    /// Negative limit load factor \[g\].
    pub limit_negative_g: f64,
    /// Airplane mass ratio mu \[1\].
    pub gust_mass_ratio: f64,
    /// Gust alleviation factor K_g \[1\].
    pub gust_alleviation_factor: f64,
    /// Derived gust velocity at V_C \[m/s\].
    pub gust_vc_mps: f64,
    /// Derived gust velocity at V_D \[m/s\].
    pub gust_vd_mps: f64,
    /// Gust load factors at V_C, up and down gust \[g\].
    pub gust_n_at_vc: (f64, f64),
    /// Gust load factors at V_D, up and down gust \[g\].
    pub gust_n_at_vd: (f64, f64),
    /// Lift-curve slope \[1/rad\].
    pub lift_curve_slope_per_rad: f64,
    /// Density the EAS refer to \[kg/m^3\].
    pub air_density_kgpm3: f64,
}

impl VnDiagram {
    /// The diagram of aircraft `a` with the limit load factors `lf`.
    #[must_use]
    pub fn new(a: &Aircraft, lf: &LoadFactorLimits) -> Self {
        let weight_n = a.mass_kg * G0;
        let wing_loading_pa = weight_n / a.wing_area_m2;
        let v_s1 = stall_speed_mps(a, a.cl_max);
        let v_s_inv = stall_speed_mps(a, a.cl_min);
        let mu = 2.0 * wing_loading_pa
            / (a.air_density_kgpm3 * a.mean_chord_m * a.lift_curve_slope_per_rad * G0);
        let k_g = 0.88 * mu / (5.3 + mu);
        let mut d = VnDiagram {
            weight_n,
            wing_loading_pa,
            v_s1_mps: v_s1,
            v_s_inv_mps: v_s_inv,
            v_a_mps: v_s1 * lf.limit_positive_g.sqrt(),
            v_g_mps: v_s_inv * (-lf.limit_negative_g).sqrt(),
            v_c_mps: a.v_c_mps,
            v_d_mps: a.v_d_mps,
            limit_positive_g: lf.limit_positive_g,
            limit_negative_g: lf.limit_negative_g,
            gust_mass_ratio: mu,
            gust_alleviation_factor: k_g,
            gust_vc_mps: a.gust_vc_mps,
            gust_vd_mps: a.gust_vd_mps,
            gust_n_at_vc: (0.0, 0.0),
            gust_n_at_vd: (0.0, 0.0),
            lift_curve_slope_per_rad: a.lift_curve_slope_per_rad,
            air_density_kgpm3: a.air_density_kgpm3,
        };
        d.gust_n_at_vc = (
            d.gust_n(a.v_c_mps, a.gust_vc_mps),
            d.gust_n(a.v_c_mps, -a.gust_vc_mps),
        );
        d.gust_n_at_vd = (
            d.gust_n(a.v_d_mps, a.gust_vd_mps),
            d.gust_n(a.v_d_mps, -a.gust_vd_mps),
        );
        d
    }

    /// Positive stall line (V / V_S1)^2 \[g\] at `v_mps` \[m/s EAS\].
    #[must_use]
    pub fn stall_n_positive(&self, v_mps: f64) -> f64 {
        (v_mps / self.v_s1_mps).powi(2)
    }

    /// Negative stall line -(V / V_S,inv)^2 \[g\].
    #[must_use]
    pub fn stall_n_negative(&self, v_mps: f64) -> f64 {
        -(v_mps / self.v_s_inv_mps).powi(2)
    }

    /// Gust load factor \[g\] at `v_mps` \[m/s EAS\] for a derived gust `u_de_mps` \[m/s\] (up > 0).
    #[must_use]
    pub fn gust_n(&self, v_mps: f64, u_de_mps: f64) -> f64 {
        1.0 + self.gust_alleviation_factor
            * u_de_mps
            * v_mps
            * self.lift_curve_slope_per_rad
            * self.air_density_kgpm3
            / (2.0 * self.wing_loading_pa)
    }

    /// Upper boundary of the manoeuvring envelope at `v_mps` \[g\]; `None` beyond V_D or below 0.
    #[must_use]
    pub fn n_max(&self, v_mps: f64) -> Option<f64> {
        if !(0.0..=self.v_d_mps).contains(&v_mps) {
            return None;
        }
        Some(self.stall_n_positive(v_mps).min(self.limit_positive_g))
    }

    /// Lower boundary of the manoeuvring envelope at `v_mps` \[g\]; `None` beyond V_D or below 0.
    #[must_use]
    pub fn n_min(&self, v_mps: f64) -> Option<f64> {
        if !(0.0..=self.v_d_mps).contains(&v_mps) {
            return None;
        }
        let structural = if v_mps <= self.v_c_mps {
            self.limit_negative_g
        } else {
            self.limit_negative_g * (self.v_d_mps - v_mps) / (self.v_d_mps - self.v_c_mps)
        };
        Some(self.stall_n_negative(v_mps).max(structural))
    }

    /// Whether the point (`v_mps` \[m/s EAS\], `n_z` \[g\]) lies inside (or on) the manoeuvring
    /// envelope.
    #[must_use]
    pub fn contains(&self, v_mps: f64, n_z: f64) -> bool {
        match (self.n_min(v_mps), self.n_max(v_mps)) {
            (Some(lo), Some(hi)) => n_z >= lo && n_z <= hi,
            _ => false,
        }
    }

    /// The closed envelope boundary as (V \[m/s\], n \[g\]) points, counter-clockwise from the
    /// origin, with `steps` points on each stall curve.
    #[must_use]
    pub fn envelope_polyline(&self, steps: usize) -> Vec<(f64, f64)> {
        let steps = steps.max(2);
        let mut p = Vec::with_capacity(2 * steps + 6);
        // Lower side: negative stall from 0 to V_G (or V_C, whichever first), negative limit.
        let v_g = self.v_g_mps.min(self.v_c_mps);
        for i in 0..=steps {
            let v = v_g * i as f64 / steps as f64;
            p.push((v, self.stall_n_negative(v).max(self.limit_negative_g)));
        }
        p.push((self.v_c_mps, self.n_min(self.v_c_mps).unwrap_or(0.0)));
        p.push((self.v_d_mps, 0.0));
        p.push((self.v_d_mps, self.limit_positive_g));
        let v_a = self.v_a_mps.min(self.v_d_mps);
        p.push((v_a, self.limit_positive_g.min(self.stall_n_positive(v_a))));
        for i in (0..steps).rev() {
            let v = v_a * i as f64 / steps as f64;
            p.push((v, self.stall_n_positive(v)));
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::Limits;

    fn paper() -> VnDiagram {
        let l = Limits::paper();
        VnDiagram::new(&l.aircraft, &l.load_factor)
    }

    /// By hand: W = 3.01 x 9.80665 = 29.5180 N, W/S = 73.7950 Pa;
    /// V_S1 = sqrt(2 x 73.795 / (1.225 x 1.2)) = 10.0201 m/s; V_A = 10.0201 sqrt(2.5) = 15.8431;
    /// V_S,inv = sqrt(2 x 73.795 / (1.225 x 0.8)) = 12.2720; V_G = V_S,inv (n_neg = -1).
    #[test]
    fn characteristic_speeds_by_hand() {
        let d = paper();
        assert!((d.weight_n - 29.518_016_5).abs() < 1e-6);
        assert!((d.wing_loading_pa - 73.795_04).abs() < 1e-4);
        assert!((d.v_s1_mps - 10.020_05).abs() < 1e-4, "{}", d.v_s1_mps);
        assert!((d.v_a_mps - 15.843_09).abs() < 1e-4, "{}", d.v_a_mps);
        assert!((d.v_s_inv_mps - 12.272_01).abs() < 1e-4);
        assert!((d.v_g_mps - d.v_s_inv_mps).abs() < 1e-12);
    }

    /// By hand: mu = 2 x 73.795 / (1.225 x 0.20 x 5.236 x 9.80665) = 11.7317;
    /// K_g = 0.88 x 11.7317 / (5.3 + 11.7317) = 0.606158;
    /// n at V_C = 1 + 0.606158 x 15.24 x 21.16 x 5.236 x 1.225 / (2 x 73.795) = 9.4945.
    #[test]
    fn gust_load_factor_at_vc_by_hand() {
        let d = paper();
        assert!(
            (d.gust_mass_ratio - 11.7317).abs() < 1e-3,
            "{}",
            d.gust_mass_ratio
        );
        assert!((d.gust_alleviation_factor - 0.606_158).abs() < 1e-5);
        let dn = 0.606_158 * 15.24 * 21.16 * 5.236 * 1.225 / (2.0 * 73.795_04);
        assert!(
            (d.gust_n_at_vc.0 - (1.0 + dn)).abs() < 1e-4,
            "{:?}",
            d.gust_n_at_vc
        );
        assert!((d.gust_n_at_vc.0 - 9.4945).abs() < 1e-3);
        assert!((d.gust_n_at_vc.1 - (1.0 - dn)).abs() < 1e-4);
        // Half the gust at 1.4 V_C: 1 + dn x 0.5 x 1.4.
        assert!((d.gust_n_at_vd.0 - (1.0 + dn * 0.5 * 29.62 / 21.16)).abs() < 1e-4);
    }

    #[test]
    fn envelope_boundaries() {
        let d = paper();
        assert_eq!(d.n_max(d.v_s1_mps), Some(1.0 + 0.0 * d.v_s1_mps));
        assert_eq!(d.n_max(20.0), Some(2.5));
        assert!((d.n_max(12.0).unwrap() - (12.0f64 / d.v_s1_mps).powi(2)).abs() < 1e-12);
        assert_eq!(d.n_min(15.0), Some(-1.0));
        // Half-way from V_C to V_D: -0.5.
        let v = 0.5 * (21.16 + 29.62);
        assert!((d.n_min(v).unwrap() + 0.5).abs() < 1e-12);
        assert_eq!(d.n_max(30.0), None);
        assert!(d.contains(20.0, 1.0));
        assert!(d.contains(20.0, 2.5));
        assert!(!d.contains(20.0, 2.6));
        assert!(!d.contains(8.0, 1.0)); // below the 1 g stall speed
        assert!(!d.contains(31.0, 1.0)); // beyond V_D
        let poly = d.envelope_polyline(20);
        assert_eq!(poly.first(), Some(&(0.0, 0.0)));
        assert!(poly.contains(&(d.v_d_mps, 2.5)));
    }
}

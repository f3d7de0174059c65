//! Aerodynamics, propulsion and geometry of the Table 1 aircraft with its morphing wing tips.

use crate::profile::{AircraftConfig, WingConfig};

/// Wing span and area between stowed (folded tip units) and deployed (Table 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WingGeometry {
    /// Deployed span, m (paper Table 1: 2.00 m).
    pub deployed_span_m: f64,
    /// Stowed span, m: the deployed span less both tip segments' extension
    /// (2 x units x (144 mm - 66 mm), paper section 2.1).
    pub stowed_span_m: f64,
    /// Chord, m (paper Table 1: 0.20 m; the wing is rectangular).
    pub chord_m: f64,
    /// Deployed area, m^2 (paper Table 1: 0.40 m^2).
    pub deployed_area_m2: f64,
}

impl WingGeometry {
    /// The geometry of `aircraft` with the tip segments of `wing`.
    pub fn new(aircraft: &AircraftConfig, wing: &WingConfig) -> Self {
        let extension = wing.expanded_rib_spacing_m - wing.folded_rib_spacing_m;
        Self {
            deployed_span_m: aircraft.span_m,
            stowed_span_m: aircraft.span_m - 2.0 * f64::from(wing.units_per_side) * extension,
            chord_m: aircraft.chord_m,
            deployed_area_m2: aircraft.area_m2,
        }
    }

    /// Span, m, at deployment fraction `f` (0 stowed .. 1 deployed).
    pub fn span(&self, f: f64) -> f64 {
        let f = f.clamp(0.0, 1.0);
        self.stowed_span_m + f * (self.deployed_span_m - self.stowed_span_m)
    }

    /// Area, m^2, at deployment fraction `f`: the deployed area less the chord times the span
    /// not yet extended (the wing is rectangular).
    pub fn area(&self, f: f64) -> f64 {
        self.deployed_area_m2 - (self.deployed_span_m - self.span(f)) * self.chord_m
    }
}

/// Aerodynamic coefficients at one configuration and angle of attack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AeroCoefficients {
    /// Lift coefficient (referred to the current area).
    pub cl: f64,
    /// Drag coefficient (referred to the current area).
    pub cd: f64,
    /// Whether the lift coefficient sits at a stall limit.
    pub stalled: bool,
}

/// The aerodynamic and propulsive model.
#[derive(Debug, Clone)]
pub struct AeroModel {
    cfg: AircraftConfig,
    geometry: WingGeometry,
}

impl AeroModel {
    /// The model of `aircraft` with the wing tips of `wing`.
    pub fn new(aircraft: &AircraftConfig, wing: &WingConfig) -> Self {
        Self {
            cfg: aircraft.clone(),
            geometry: WingGeometry::new(aircraft, wing),
        }
    }

    /// The wing geometry.
    pub fn geometry(&self) -> &WingGeometry {
        &self.geometry
    }

    /// Mass, kg (paper Table 1).
    pub fn mass(&self) -> f64 {
        self.cfg.mass_kg
    }

    /// The configuration.
    pub fn config(&self) -> &AircraftConfig {
        &self.cfg
    }

    /// Aspect ratio b^2 / S at deployment fraction `f` (paper Table 1: 10 deployed).
    pub fn aspect_ratio(&self, f: f64) -> f64 {
        let b = self.geometry.span(f);
        b * b / self.geometry.area(f)
    }

    /// Finite-wing lift-curve slope, 1/rad (Helmholtz: a0 / (1 + a0 / (pi e AR))).
    pub fn lift_slope(&self, f: f64) -> f64 {
        let a0 = self.cfg.airfoil_lift_slope_per_rad;
        a0 / (1.0 + a0 / (std::f64::consts::PI * self.cfg.oswald_efficiency * self.aspect_ratio(f)))
    }

    /// Induced-drag factor k = 1 / (pi e AR).
    pub fn induced_drag_factor(&self, f: f64) -> f64 {
        1.0 / (std::f64::consts::PI * self.cfg.oswald_efficiency * self.aspect_ratio(f))
    }

    /// Lift coefficient of angle of attack `alpha` rad, unclipped.
    pub fn cl_linear(&self, alpha: f64, f: f64) -> f64 {
        self.lift_slope(f) * (alpha - self.cfg.zero_lift_aoa_deg.to_radians())
    }

    /// Angle of attack (rad) giving lift coefficient `cl` on the linear lift curve.
    pub fn alpha_for_cl(&self, cl: f64, f: f64) -> f64 {
        cl / self.lift_slope(f) + self.cfg.zero_lift_aoa_deg.to_radians()
    }

    /// Coefficients at angle of attack `alpha` rad: a linear lift curve clipped at
    /// [cl_min, cl_max] (no post-stall lift loss: the autopilot never commands beyond), and the
    /// parabolic drag polar CD = CD0 (S_deployed / S) + k CL^2.
    pub fn coefficients(&self, alpha: f64, f: f64) -> AeroCoefficients {
        let lin = self.cl_linear(alpha, f);
        let cl = lin.clamp(self.cfg.cl_min, self.cfg.cl_max);
        // CD0 is a property of the whole aircraft referred to the deployed area: the parasite
        // drag force does not shrink with the wing tips folded.
        let cd0 = self.cfg.cd0 * self.geometry.deployed_area_m2 / self.geometry.area(f);
        AeroCoefficients {
            cl,
            cd: cd0 + self.induced_drag_factor(f) * cl * cl,
            stalled: lin != cl,
        }
    }

    /// Thrust, N, along body x at `throttle` (0..1) and true airspeed `v` m/s: the linear lapse
    /// T = throttle T_static (1 - V / V_0), never negative.
    pub fn thrust(&self, throttle: f64, v: f64) -> f64 {
        let lapse = (1.0 - v / self.cfg.thrust_zero_airspeed_m_s).max(0.0);
        throttle.clamp(0.0, 1.0) * self.cfg.static_thrust_n * lapse
    }

    /// Largest thrust at airspeed `v`, N.
    pub fn max_thrust(&self, v: f64) -> f64 {
        self.thrust(1.0, v)
    }

    /// 1-g stall speed, m/s, at density `rho` and deployment fraction `f`:
    /// V_S1 = sqrt(2 W / (rho S CL_max)).
    pub fn stall_speed(&self, rho: f64, f: f64) -> f64 {
        let w = self.cfg.mass_kg * crate::atmosphere::G0;
        (2.0 * w / (rho * self.geometry.area(f) * self.cfg.cl_max)).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_1_geometry() {
        let m = AeroModel::new(&AircraftConfig::default(), &WingConfig::default());
        let g = m.geometry();
        assert!((g.span(1.0) - 2.0).abs() < 1e-12);
        assert!((g.area(1.0) - 0.40).abs() < 1e-12);
        // Paper Table 1: aspect ratio 10.
        assert!((m.aspect_ratio(1.0) - 10.0).abs() < 1e-9);
        // Five units per tip, 78 mm each (section 2.1): 0.78 m shorter stowed.
        assert!((g.span(0.0) - 1.22).abs() < 1e-9);
        assert!((g.area(0.0) - 0.244).abs() < 1e-9);
    }

    #[test]
    fn lift_is_clipped_at_the_stall_limits() {
        let m = AeroModel::new(&AircraftConfig::default(), &WingConfig::default());
        let c = m.coefficients(30f64.to_radians(), 1.0);
        assert_eq!(c.cl, 1.2);
        assert!(c.stalled);
        let c = m.coefficients(-30f64.to_radians(), 1.0);
        assert_eq!(c.cl, -0.8);
        let a = m.alpha_for_cl(0.5, 1.0);
        assert!((m.coefficients(a, 1.0).cl - 0.5).abs() < 1e-12);
    }

    #[test]
    fn stall_speed_of_the_deployed_wing() {
        let m = AeroModel::new(&AircraftConfig::default(), &WingConfig::default());
        // sqrt(2 * 3.01 * 9.80665 / (1.225 * 0.40 * 1.2)) = 10.02 m/s.
        let v = m.stall_speed(crate::atmosphere::RHO0, 1.0);
        assert!((v - 10.02).abs() < 0.01, "{v}");
    }
}

//! Unit and span geometry (paper 2.1, eq. (11)).
//!
//! Spanwise distances are measured along the span line, outboard positive (REP-103 body FLU:
//! the left wing's span line is +y; this crate only deals in distances along it).

use serde::Serialize;

use crate::error::WingError;
use crate::params::WingParams;

/// Geometry of one Sarrus unit: rib spacing as a function of the rod angle theta (angle between
/// a rotating rod and the span line; pi/2 fully folded, 0 fully expanded).
///
/// Integrating eq. (11), x_dot = -2 l sin(theta) theta_dot, from theta = pi/2 gives
/// x(theta) = x_folded + 2 l cos(theta); with x(0) = x_expanded the rod length is
/// l = (x_expanded - x_folded) / 2 = (144 - 66) / 2 = 39 mm (paper 2.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UnitGeometry {
    /// Rib spacing at theta = pi/2 (fully folded), m.
    pub rib_spacing_folded_m: f64,
    /// Rib spacing at theta = 0 (fully expanded), m.
    pub rib_spacing_expanded_m: f64,
}

impl UnitGeometry {
    /// Rod length l, m.
    pub fn rod_length_m(&self) -> f64 {
        0.5 * (self.rib_spacing_expanded_m - self.rib_spacing_folded_m)
    }

    /// Rib spacing at rod angle theta (rad), m: x_folded + 2 l cos(theta) (eq. (11)).
    pub fn rib_spacing_m(&self, theta_rad: f64) -> f64 {
        self.rib_spacing_folded_m + 2.0 * self.rod_length_m() * theta_rad.cos()
    }

    /// Rate of change of the rib spacing, m/s: -2 l sin(theta) theta_dot (eq. (11)).
    pub fn rib_spacing_rate_m_s(&self, theta_rad: f64, theta_rate_rad_s: f64) -> f64 {
        -2.0 * self.rod_length_m() * theta_rad.sin() * theta_rate_rad_s
    }

    /// Stroke of one unit (expanded minus folded spacing), m.
    pub fn stroke_m(&self) -> f64 {
        self.rib_spacing_expanded_m - self.rib_spacing_folded_m
    }
}

/// The wing's span: a fixed inner part (fuselage half-width and fixed wing segment) and the
/// morphing segment of `units` units in series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpanGeometry {
    /// One unit's geometry.
    pub unit: UnitGeometry,
    /// Number of units in the morphing segment.
    pub units: usize,
    /// Semi-span from the plane of symmetry to the morphing segment's root rib, m.
    pub fixed_inner_semi_span_m: f64,
}

impl SpanGeometry {
    /// The span geometry of `units` units with the given parameters.
    pub fn new(params: &WingParams, units: usize) -> Result<Self, WingError> {
        if units == 0 {
            return Err(WingError::InvalidRequest {
                field: "units",
                message: "must be at least 1, got 0".into(),
            });
        }
        Ok(SpanGeometry {
            unit: UnitGeometry {
                rib_spacing_folded_m: params.geometry.rib_spacing_folded_m,
                rib_spacing_expanded_m: params.geometry.rib_spacing_expanded_m,
            },
            units,
            fixed_inner_semi_span_m: params.geometry.fixed_inner_semi_span_m,
        })
    }

    /// Morphing segment length with every unit fully folded, m.
    pub fn folded_segment_length_m(&self) -> f64 {
        self.units as f64 * self.unit.rib_spacing_folded_m
    }

    /// Morphing segment length with every unit fully expanded, m.
    pub fn deployed_segment_length_m(&self) -> f64 {
        self.units as f64 * self.unit.rib_spacing_expanded_m
    }

    /// Semi-span for a given morphing segment length, m.
    pub fn semi_span_m(&self, segment_length_m: f64) -> f64 {
        self.fixed_inner_semi_span_m + segment_length_m
    }

    /// Semi-span with the segment fully folded, m.
    pub fn folded_semi_span_m(&self) -> f64 {
        self.semi_span_m(self.folded_segment_length_m())
    }

    /// Semi-span with the segment fully expanded, m.
    pub fn deployed_semi_span_m(&self) -> f64 {
        self.semi_span_m(self.deployed_segment_length_m())
    }

    /// Span (tip to tip, both wings) folded, m.
    pub fn span_folded_m(&self) -> f64 {
        2.0 * self.folded_semi_span_m()
    }

    /// Span (tip to tip, both wings) fully deployed, m.
    pub fn span_deployed_m(&self) -> f64 {
        2.0 * self.deployed_semi_span_m()
    }

    /// Span ratio: a semi-span over the folded semi-span (1 folded).
    pub fn span_ratio(&self, semi_span_m: f64) -> f64 {
        semi_span_m / self.folded_semi_span_m()
    }

    /// Extension fraction of the morphing segment: 0 fully folded, 1 fully expanded.
    pub fn extension_fraction(&self, segment_length_m: f64) -> f64 {
        (segment_length_m - self.folded_segment_length_m())
            / (self.deployed_segment_length_m() - self.folded_segment_length_m())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_geometry() {
        let g = SpanGeometry::new(&WingParams::default(), 5).unwrap();
        assert!((g.unit.rod_length_m() - 0.039).abs() < 1e-15);
        assert!((g.unit.rib_spacing_m(std::f64::consts::FRAC_PI_2) - 0.066).abs() < 1e-15);
        assert!((g.unit.rib_spacing_m(0.0) - 0.144).abs() < 1e-15);
        // paper 2.1: (144 - 66) / 66 = 118.18 %
        let change = (g.unit.rib_spacing_expanded_m - g.unit.rib_spacing_folded_m)
            / g.unit.rib_spacing_folded_m;
        assert!((change - 1.1818).abs() < 1e-4);
        // Table 1: 2.00 m span with five units deployed
        assert!((g.span_deployed_m() - 2.0).abs() < 1e-12);
        assert!((g.span_folded_m() - 2.0 * (0.28 + 0.33)).abs() < 1e-12);
        assert!((g.extension_fraction(g.folded_segment_length_m())).abs() < 1e-15);
        assert!((g.extension_fraction(g.deployed_segment_length_m()) - 1.0).abs() < 1e-15);
        assert!((g.span_ratio(g.folded_semi_span_m()) - 1.0).abs() < 1e-15);
        // eq. (11) by finite difference
        let (th, w, h) = (0.7, 3.0, 1e-6);
        let fd = (g.unit.rib_spacing_m(th + w * h) - g.unit.rib_spacing_m(th - w * h)) / (2.0 * h);
        assert!((fd - g.unit.rib_spacing_rate_m_s(th, w)).abs() < 1e-8);
    }

    #[test]
    fn zero_units_rejected() {
        assert!(SpanGeometry::new(&WingParams::default(), 0).is_err());
    }
}

//! Wing parameters: the YAML file, its defaults and their validation.
//!
//! Every number the paper gives carries its section or equation; every default it does not give
//! is named with its source or reasoning here and in the shipped file `config/wing.yaml`
//! ([`DEFAULT_YAML`]), which is the same set of values (a test checks that).
//!
//! A YAML file may give only some fields: the rest take their defaults. Unknown fields are
//! rejected (a misspelt field would otherwise be silently ignored).

use std::f64::consts::FRAC_PI_2;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Location, WingError};

/// The shipped default parameter file, with every default commented with its source.
pub const DEFAULT_YAML: &str = include_str!("../config/wing.yaml");

/// Number of torsion springs per unit: one at the root of each of the six rotating rods
/// (paper 2.1, 3.1, eq. (17)).
pub const SPRINGS_PER_UNIT: usize = 6;
/// Number of rotating rods per unit: three Sarrus double-link pairs (paper 2.1, eq. (8)).
pub const RODS_PER_UNIT: usize = 6;

/// All parameters of the deployment models.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct WingParams {
    /// Unit and wing geometry.
    pub geometry: GeometryParams,
    /// Masses and stiffnesses of one unit.
    pub unit: UnitParams,
    /// The snap-fit lock (paper 2.3).
    pub lock: LockParams,
    /// The spring-slider chain of paper 3.2.
    pub paper_chain: PaperChainParams,
    /// Integration settings and output sampling.
    pub simulation: SimulationParams,
}

/// Unit geometry and the span of the wing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeometryParams {
    /// Rib spacing of a fully folded unit (rod angle 90 deg), m. Paper 2.1: 66 mm.
    pub rib_spacing_folded_m: f64,
    /// Rib spacing of a fully expanded unit (rod angle 0), m. Paper 2.1: 144 mm.
    pub rib_spacing_expanded_m: f64,
    /// Semi-span from the aircraft's plane of symmetry to the root rib of the morphing segment
    /// (fuselage half-width plus the fixed inner wing segment), m. Not in the paper: chosen so
    /// that the deployed semi-span with five units is 1.00 m (Table 1: 2.00 m span; Figure 5:
    /// five units): 1.00 - 5 x 0.144 = 0.28 m.
    pub fixed_inner_semi_span_m: f64,
    /// Rod angle to the span line at release, rad (paper 3.1: 90 deg, fully folded). Must be in
    /// (0, pi/2].
    pub release_angle_rad: f64,
}

impl Default for GeometryParams {
    fn default() -> Self {
        GeometryParams {
            rib_spacing_folded_m: 0.066,   // paper 2.1
            rib_spacing_expanded_m: 0.144, // paper 2.1
            fixed_inner_semi_span_m: 0.28, // Table 1 span 2.00 m with the five units of Figure 5
            release_angle_rad: FRAC_PI_2,  // paper 3.1: theta(0) = 90 deg
        }
    }
}

/// Masses and stiffnesses of one modular unit (paper 3.1). The paper gives none of these
/// numbers; the defaults are estimates for a 3D-printed PLA unit with 66/144 mm rib spacing and
/// 39 mm rods (see `config/wing.yaml` for the reasoning).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UnitParams {
    /// Mass of the moving (outboard) rib with everything rigidly fixed to it: rib, axles,
    /// bearings, snap-fit deflection elements, kg (the paper's m1, eq. (9)).
    pub moving_rib_mass_kg: f64,
    /// Mass of one rotating rod, kg (the paper's m2, eq. (10)-(15)); modelled as a uniform
    /// slender rod.
    pub rod_mass_kg: f64,
    /// One of the six torsion springs (eq. (18)).
    pub spring: TorsionSpringParams,
    /// The origami skin's creases (eq. (20)-(21)).
    pub crease: CreaseParams,
}

impl Default for UnitParams {
    fn default() -> Self {
        UnitParams {
            moving_rib_mass_kg: 0.010,
            rod_mass_kg: 0.0015,
            spring: TorsionSpringParams::default(),
            crease: CreaseParams::default(),
        }
    }
}

/// A helical torsion spring, rate from eq. (18): k1 = E d^4 / (64 D_m N).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TorsionSpringParams {
    /// Young's modulus of the spring wire, Pa.
    pub youngs_modulus_pa: f64,
    /// Wire diameter d, m.
    pub wire_diameter_m: f64,
    /// Mean coil diameter D_m, m.
    pub mean_coil_diameter_m: f64,
    /// Number of active coils N (may be fractional).
    pub active_coils: f64,
}

impl Default for TorsionSpringParams {
    fn default() -> Self {
        TorsionSpringParams {
            youngs_modulus_pa: 193e9,
            wire_diameter_m: 0.0003,
            mean_coil_diameter_m: 0.0035,
            active_coils: 9.0,
        }
    }
}

impl TorsionSpringParams {
    /// Torsional rate of one spring from eq. (18), k1 = E d^4 / (64 D_m N), N m/rad.
    pub fn rate_n_m_per_rad(&self) -> f64 {
        // paper eq. (18)
        self.youngs_modulus_pa * self.wire_diameter_m.powi(4)
            / (64.0 * self.mean_coil_diameter_m * self.active_coils)
    }
}

/// The origami skin's creases, modelled as elastic hinges (eq. (20)-(21)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CreaseParams {
    /// Rotational stiffness per unit crease length k, N m/(rad m) = N/rad.
    pub stiffness_per_length_n_per_rad: f64,
    /// Length s of one crease, m.
    pub length_m: f64,
}

impl Default for CreaseParams {
    fn default() -> Self {
        CreaseParams {
            stiffness_per_length_n_per_rad: 1.0e-3,
            length_m: 0.144,
        }
    }
}

/// The snap-fit lock (paper 2.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LockParams {
    /// Energy the unit's snap-fit lock absorbs while it engages, J. A unit whose kinetic energy
    /// at theta = 0 is at least this is LOCKED, below it LOCK_FAILED. Paper 2.3: at most 1.7 mJ
    /// (beam length L < 15.5 mm); the chosen L = 16.5 mm absorbs less, so 1.7 mJ is the
    /// conservative default. Zero means an ideal lock that always engages.
    pub energy_absorption_j: f64,
}

impl Default for LockParams {
    fn default() -> Self {
        LockParams {
            energy_absorption_j: 1.7e-3, // paper 2.3: maximum energy absorption 1.7 mJ
        }
    }
}

/// The spring-slider chain of paper 3.2 (eq. (27)-(33)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PaperChainParams {
    /// Time for one spring-slider to first reach equilibrium, s: a quarter period, fixing
    /// k/m = (pi / (2 t))^2. Paper 3.2 (Figure 18): 0.1570 s.
    pub single_unit_time_s: f64,
    /// Equivalent mass m of one spring-slider, kg. `null` (the default) derives it so that the
    /// slider's spring energy at full stroke equals the single unit's potential energy at
    /// release, (3 k1 + 7 k s) theta0^2 (eq. (23)); k then follows from k/m.
    pub equivalent_mass_kg: Option<f64>,
}

impl Default for PaperChainParams {
    fn default() -> Self {
        PaperChainParams {
            single_unit_time_s: 0.1570, // paper 3.2, Figure 18
            equivalent_mass_kg: None,
        }
    }
}

/// Integration settings and output sampling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimulationParams {
    /// Relative tolerance of the adaptive Dormand-Prince 5(4) integrator.
    pub rtol: f64,
    /// Absolute tolerance (rad, rad/s, m, m/s alike).
    pub atol: f64,
    /// Largest step the integrator may take, s.
    pub max_step_s: f64,
    /// Simulated time after which the run stops even if units have not locked, s.
    pub max_time_s: f64,
    /// With locks off: how long to keep integrating after the last unit first reaches
    /// equilibrium, s (so plots and CSV show the free motion past it).
    pub free_run_tail_s: f64,
    /// Interval of the CSV time series and the plot, s (event instants are added).
    pub output_interval_s: f64,
    /// Model the fully folded state (theta = 90 deg, rib spacing 66 mm) as a hard, perfectly
    /// plastic stop for the `nonlinear` and `coupled` models. Without it, the coupled model lets
    /// units fold beyond 90 deg (rib spacing below the folded spacing), which the hardware
    /// cannot do.
    pub fold_stop: bool,
}

impl Default for SimulationParams {
    fn default() -> Self {
        SimulationParams {
            rtol: 1e-10,
            atol: 1e-12,
            max_step_s: 0.01,
            max_time_s: 10.0,
            free_run_tail_s: 0.1,
            output_interval_s: 0.001,
            fold_stop: true,
        }
    }
}

impl WingParams {
    /// Reads, parses and validates a YAML parameter file. Errors name the file, the line and the
    /// field.
    pub fn from_yaml_file(path: impl AsRef<Path>) -> Result<Self, WingError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| WingError::Io {
            path: path.to_path_buf(),
            action: "cannot read parameter file",
            source,
        })?;
        Self::from_yaml_str_at(&text, Some(path))
    }

    /// Parses and validates YAML text held in memory.
    pub fn from_yaml_str(text: &str) -> Result<Self, WingError> {
        Self::from_yaml_str_at(text, None)
    }

    fn from_yaml_str_at(text: &str, file: Option<&Path>) -> Result<Self, WingError> {
        let params = if is_blank_yaml(text) {
            WingParams::default()
        } else {
            let de = serde_yaml::Deserializer::from_str(text);
            match serde_path_to_error::deserialize::<_, WingParams>(de) {
                Ok(p) => p,
                Err(e) => {
                    let path = e.path().to_string();
                    let field = path.strip_suffix(".?").unwrap_or(&path).to_string();
                    let inner = e.into_inner();
                    let (line, column) = inner
                        .location()
                        .map(|l| (Some(l.line()), Some(l.column())))
                        .unwrap_or((None, None));
                    let line = line.or_else(|| locate_field(text, &field));
                    let message = strip_prefix_path(&strip_location(&inner.to_string()), &field);
                    return Err(WingError::Yaml {
                        location: Location {
                            file: file.map(Path::to_path_buf),
                            line,
                            column,
                        },
                        field,
                        message,
                    });
                }
            }
        };
        params.validate().map_err(|e| match e {
            WingError::InvalidParameter { field, message, .. } => WingError::InvalidParameter {
                location: Location {
                    file: file.map(Path::to_path_buf),
                    line: locate_field(text, &field),
                    column: None,
                },
                field,
                message,
            },
            other => other,
        })?;
        Ok(params)
    }

    /// The parameters as YAML (without comments).
    pub fn to_yaml(&self) -> Result<String, WingError> {
        serde_yaml::to_string(self).map_err(|e| WingError::Output {
            target: "YAML".into(),
            message: e.to_string(),
        })
    }

    /// Rejects non-physical values, naming the field (dotted path, as in the YAML file).
    pub fn validate(&self) -> Result<(), WingError> {
        let g = &self.geometry;
        positive("geometry.rib_spacing_folded_m", g.rib_spacing_folded_m)?;
        positive("geometry.rib_spacing_expanded_m", g.rib_spacing_expanded_m)?;
        if g.rib_spacing_expanded_m <= g.rib_spacing_folded_m {
            return Err(WingError::invalid(
                "geometry.rib_spacing_expanded_m",
                format!(
                    "must be larger than geometry.rib_spacing_folded_m ({} m), got {} m",
                    g.rib_spacing_folded_m, g.rib_spacing_expanded_m
                ),
            ));
        }
        non_negative(
            "geometry.fixed_inner_semi_span_m",
            g.fixed_inner_semi_span_m,
        )?;
        finite("geometry.release_angle_rad", g.release_angle_rad)?;
        if !(g.release_angle_rad > 0.0 && g.release_angle_rad <= FRAC_PI_2) {
            return Err(WingError::invalid(
                "geometry.release_angle_rad",
                format!(
                    "must be in (0, pi/2] rad (0 = expanded, pi/2 = fully folded), got {} rad",
                    g.release_angle_rad
                ),
            ));
        }
        let u = &self.unit;
        positive("unit.moving_rib_mass_kg", u.moving_rib_mass_kg)?;
        positive("unit.rod_mass_kg", u.rod_mass_kg)?;
        let s = &u.spring;
        positive("unit.spring.youngs_modulus_pa", s.youngs_modulus_pa)?;
        positive("unit.spring.wire_diameter_m", s.wire_diameter_m)?;
        positive("unit.spring.mean_coil_diameter_m", s.mean_coil_diameter_m)?;
        if s.mean_coil_diameter_m <= s.wire_diameter_m {
            return Err(WingError::invalid(
                "unit.spring.mean_coil_diameter_m",
                format!(
                    "must be larger than the wire diameter ({} m), got {} m",
                    s.wire_diameter_m, s.mean_coil_diameter_m
                ),
            ));
        }
        positive("unit.spring.active_coils", s.active_coils)?;
        let c = &u.crease;
        non_negative(
            "unit.crease.stiffness_per_length_n_per_rad",
            c.stiffness_per_length_n_per_rad,
        )?;
        non_negative("unit.crease.length_m", c.length_m)?;
        non_negative("lock.energy_absorption_j", self.lock.energy_absorption_j)?;
        positive(
            "paper_chain.single_unit_time_s",
            self.paper_chain.single_unit_time_s,
        )?;
        if let Some(m) = self.paper_chain.equivalent_mass_kg {
            positive("paper_chain.equivalent_mass_kg", m)?;
        }
        let sim = &self.simulation;
        positive("simulation.rtol", sim.rtol)?;
        if sim.rtol > 1e-2 {
            return Err(WingError::invalid(
                "simulation.rtol",
                format!(
                    "must be at most 1e-2 for meaningful lock times, got {}",
                    sim.rtol
                ),
            ));
        }
        if sim.rtol < 1e-14 {
            return Err(WingError::invalid(
                "simulation.rtol",
                format!(
                    "must be at least 1e-14 (below that the step size underflows in double \
                     precision), got {}",
                    sim.rtol
                ),
            ));
        }
        positive("simulation.atol", sim.atol)?;
        positive("simulation.max_step_s", sim.max_step_s)?;
        positive("simulation.max_time_s", sim.max_time_s)?;
        non_negative("simulation.free_run_tail_s", sim.free_run_tail_s)?;
        positive("simulation.output_interval_s", sim.output_interval_s)?;
        Ok(())
    }

    /// Torsional rate of one spring, eq. (18), N m/rad.
    pub fn spring_rate_n_m_per_rad(&self) -> f64 {
        self.unit.spring.rate_n_m_per_rad()
    }

    /// The unit's potential-energy coefficient K in V = K theta^2, K = 3 k1 + 7 k s (eq. (23)),
    /// N m/rad. See the crate's `docs` module for why the crease term is 7 k s.
    pub fn potential_coefficient_n_m_per_rad(&self) -> f64 {
        let k1 = self.spring_rate_n_m_per_rad();
        let ks = self.unit.crease.stiffness_per_length_n_per_rad * self.unit.crease.length_m;
        // paper eq. (23): V = (3 k1 + 7 k s) theta^2
        3.0 * k1 + 7.0 * ks
    }

    /// Rod length l = (rib spacing expanded - folded) / 2, from eq. (11) integrated from 90 deg
    /// to 0, m.
    pub fn rod_length_m(&self) -> f64 {
        0.5 * (self.geometry.rib_spacing_expanded_m - self.geometry.rib_spacing_folded_m)
    }
}

fn finite(field: &str, v: f64) -> Result<(), WingError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(WingError::invalid(
            field,
            format!("must be a finite number, got {v}"),
        ))
    }
}

fn positive(field: &str, v: f64) -> Result<(), WingError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(WingError::invalid(field, format!("must be > 0, got {v}")))
    }
}

fn non_negative(field: &str, v: f64) -> Result<(), WingError> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(WingError::invalid(field, format!("must be >= 0, got {v}")))
    }
}

fn is_blank_yaml(text: &str) -> bool {
    text.lines().all(|l| {
        let t = l.trim();
        t.is_empty() || t.starts_with('#') || t == "---" || t == "..."
    })
}

/// serde_yaml embeds " at line L column C" in its messages; the location is reported
/// separately.
fn strip_location(msg: &str) -> String {
    let mut out = String::with_capacity(msg.len());
    let mut rest = msg;
    while let Some(i) = rest.find(" at line ") {
        out.push_str(&rest[..i]);
        let tail = &rest[i + " at line ".len()..];
        let digits = |s: &str| s.find(|c: char| !c.is_ascii_digit()).unwrap_or(s.len());
        let after_line = &tail[digits(tail)..];
        rest = match after_line.strip_prefix(" column ") {
            Some(c) => &c[digits(c)..],
            None => after_line,
        };
    }
    out.push_str(rest);
    out
}

/// serde_yaml prefixes messages with the field path; the path is reported separately.
fn strip_prefix_path(msg: &str, field: &str) -> String {
    msg.strip_prefix(&format!("{field}: "))
        .unwrap_or(msg)
        .to_string()
}

/// Finds the 1-based line of a dotted field path (`unit.spring.wire_diameter_m`) in block-style
/// YAML, by following the indentation of the keys.
pub(crate) fn locate_field(text: &str, dotted: &str) -> Option<usize> {
    let want: Vec<&str> = dotted.split('.').filter(|s| !s.is_empty()).collect();
    if want.is_empty() {
        return None;
    }
    let mut stack: Vec<(usize, String)> = Vec::new();
    let mut best: Option<(usize, usize)> = None; // (depth matched, line)
    for (i, raw) in text.lines().enumerate() {
        let line = match raw.find('#') {
            Some(p) if !raw[..p].contains(['"', '\'']) => &raw[..p],
            _ => raw,
        };
        if line.trim().is_empty() || line.trim_start().starts_with('-') {
            continue;
        }
        let indent = line.len() - line.trim_start().len();
        let Some(colon) = line.find(':') else {
            continue;
        };
        let key = line[..colon].trim().trim_matches(['"', '\'']);
        if key.is_empty() || key.contains(' ') {
            continue;
        }
        while stack.last().is_some_and(|(ind, _)| *ind >= indent) {
            stack.pop();
        }
        stack.push((indent, key.to_string()));
        let depth = stack
            .iter()
            .zip(want.iter())
            .take_while(|((_, k), w)| k == *w)
            .count();
        if depth == stack.len() && best.is_none_or(|(d, _)| depth > d) {
            best = Some((depth, i + 1));
            if depth == want.len() {
                break;
            }
        }
    }
    best.map(|(_, line)| line)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_yaml_equals_defaults() {
        let p = WingParams::from_yaml_str(DEFAULT_YAML).expect("shipped YAML parses");
        assert_eq!(p, WingParams::default());
    }

    #[test]
    fn locate_nested_field() {
        let text = "unit:\n  rod_mass_kg: 1\n  spring:\n    # c\n    wire_diameter_m: -1\n\
                    lock:\n  energy_absorption_j: 2\n";
        assert_eq!(locate_field(text, "unit.spring.wire_diameter_m"), Some(5));
        assert_eq!(locate_field(text, "lock.energy_absorption_j"), Some(7));
        assert_eq!(locate_field(text, "unit.rod_mass_kg"), Some(2));
        // a field that is not in the text: the nearest enclosing section
        assert_eq!(locate_field(text, "unit.moving_rib_mass_kg"), Some(1));
    }

    #[test]
    fn validation_names_file_line_and_field() {
        let text = "unit:\n  rod_mass_kg: -0.001\n";
        let err = WingParams::from_yaml_str(text).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("unit.rod_mass_kg"), "{msg}");
        assert!(msg.contains(":2"), "{msg}");
        assert!(msg.contains("-0.001"), "{msg}");
    }

    #[test]
    fn unknown_field_is_rejected_with_its_line() {
        let text = "unit:\n  rod_mass_kg: 0.001\n  rod_mas_kg: 0.002\n";
        let err = WingParams::from_yaml_str(text).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("rod_mas_kg"), "{msg}");
        assert!(msg.contains(":3"), "{msg}");
    }

    #[test]
    fn wrong_type_names_field() {
        let text = "simulation:\n  rtol: fast\n";
        let err = WingParams::from_yaml_str(text).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("simulation.rtol"), "{msg}");
        assert!(msg.contains(":2"), "{msg}");
    }

    #[test]
    fn partial_file_keeps_other_defaults() {
        let p = WingParams::from_yaml_str("lock:\n  energy_absorption_j: 0.004\n").unwrap();
        assert_eq!(p.lock.energy_absorption_j, 0.004);
        assert_eq!(p.unit, UnitParams::default());
        assert_eq!(
            WingParams::from_yaml_str("# nothing\n").unwrap(),
            WingParams::default()
        );
    }

    #[test]
    fn non_physical_values_are_rejected() {
        let cases = [
            (
                "geometry:\n  release_angle_rad: 2.0\n",
                "geometry.release_angle_rad",
            ),
            (
                "geometry:\n  release_angle_rad: 0.0\n",
                "geometry.release_angle_rad",
            ),
            (
                "geometry:\n  rib_spacing_expanded_m: 0.05\n",
                "geometry.rib_spacing_expanded_m",
            ),
            (
                "unit:\n  moving_rib_mass_kg: 0\n",
                "unit.moving_rib_mass_kg",
            ),
            (
                "unit:\n  spring:\n    active_coils: 0\n",
                "unit.spring.active_coils",
            ),
            (
                "unit:\n  spring:\n    youngs_modulus_pa: .nan\n",
                "unit.spring.youngs_modulus_pa",
            ),
            (
                "unit:\n  crease:\n    length_m: -1\n",
                "unit.crease.length_m",
            ),
            (
                "lock:\n  energy_absorption_j: -1\n",
                "lock.energy_absorption_j",
            ),
            (
                "paper_chain:\n  single_unit_time_s: 0\n",
                "paper_chain.single_unit_time_s",
            ),
            (
                "paper_chain:\n  equivalent_mass_kg: -2\n",
                "paper_chain.equivalent_mass_kg",
            ),
            ("simulation:\n  rtol: 0.5\n", "simulation.rtol"),
        ];
        for (text, field) in cases {
            let err = WingParams::from_yaml_str(text).unwrap_err();
            match &err {
                WingError::InvalidParameter {
                    field: f, location, ..
                } => {
                    assert_eq!(f, field, "{text}");
                    assert!(location.line.is_some(), "{err}");
                }
                other => panic!("{text}: unexpected {other}"),
            }
        }
    }

    #[test]
    fn spring_rate_eq18() {
        let s = TorsionSpringParams {
            youngs_modulus_pa: 200e9,
            wire_diameter_m: 1e-3,
            mean_coil_diameter_m: 1e-2,
            active_coils: 5.0,
        };
        // 200e9 * 1e-12 / (64 * 1e-2 * 5) = 0.2 / 3.2
        assert!((s.rate_n_m_per_rad() - 0.0625).abs() < 1e-15);
    }
}

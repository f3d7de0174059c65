//! Structural limits, the structural-response model and the per-sample margins.
//!
//! The defaults are the paper's (see `config/limits.yaml`, shipped in the crate and returned
//! by [`Limits::shipped_yaml`], for every value's section or reasoning). Load factors are in g
//! (`g0` = [`crate::G0`]), stresses in Pa, lengths in m, speeds in m/s (EAS).
//!
//! Structural-response model (an assumption; the paper gives one FSI case only): the peak
//! skeleton stress and the peak skin deflection scale linearly with `|n_z|` from the FSI
//! reference case (paper sect. 4.3), which is taken to be level flight at
//! `reference_load_factor_g` (default 1.9 g, the FSI case's own lift). Negative load factors load the structure the other
//! way with the same magnitude (symmetric allowables assumed).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Origin, Result};
use crate::filter::FilterSpec;

/// Limit load factors, factor of safety and warning level.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LoadFactorLimits {
    /// Positive limit load factor \[g\] (paper sect. 5: +2.5).
    pub limit_positive_g: f64,
    /// Negative limit load factor \[g\], negative (paper sect. 5: -1.0).
    pub limit_negative_g: f64,
    /// Factor of safety, ultimate = limit x this \[1\] (14 CFR 23.303: 1.5).
    pub factor_of_safety: f64,
    /// WARNING beyond this fraction of the limit on the side of `n_z` \[1\] (default 0.9).
    pub warning_fraction: f64,
}

impl Default for LoadFactorLimits {
    fn default() -> Self {
        LoadFactorLimits {
            limit_positive_g: 2.5,  // paper sect. 5
            limit_negative_g: -1.0, // paper sect. 5
            factor_of_safety: 1.5,  // 14 CFR 23.303 (not in the paper)
            warning_fraction: 0.9,  // ours, see config/limits.yaml
        }
    }
}

/// Material allowables \[Pa\].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Materials {
    /// Skeleton (PLA) yield strength \[Pa\] (paper sect. 4.1/4.3: 60 MPa): the skeleton allowable.
    pub skeleton_yield_pa: f64,
    /// Bearing and axle (stainless steel) yield strength \[Pa\] (paper sect. 4.3: 260 MPa).
    pub bearing_yield_pa: f64,
    /// Skin (PET) yield strength \[Pa\] (paper sect. 4.3: 50 MPa).
    pub skin_yield_pa: f64,
}

impl Default for Materials {
    fn default() -> Self {
        Materials {
            skeleton_yield_pa: 60.0e6, // paper sect. 4.1, 4.3 (PLA)
            bearing_yield_pa: 260.0e6, // paper sect. 4.3 (stainless steel)
            skin_yield_pa: 50.0e6,     // paper sect. 4.3 (PET)
        }
    }
}

/// The FSI reference case and the skin deflection criterion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FsiReference {
    /// Peak skeleton stress in the FSI case \[Pa\] (paper sect. 4.3: 10.356 MPa).
    pub skeleton_stress_pa: f64,
    /// Peak skin out-of-plane deflection in the FSI case \[m\] (paper sect. 4.3: 1.47 mm).
    pub skin_deflection_m: f64,
    /// Load factor the FSI case is taken to correspond to \[g\] (assumption: level cruise, 1 g).
    pub reference_load_factor_g: f64,
    /// Skin deflection criterion as a fraction of the chord \[1\] (paper sect. 4.3: 0.5 %).
    pub skin_criterion_fraction: f64,
    /// Chord the criterion applies to \[m\] (default 0.40 m as the paper computes it, sect. 4.3;
    /// Table 1's chord is 0.20 m: see config/limits.yaml).
    pub skin_criterion_chord_m: f64,
}

impl Default for FsiReference {
    fn default() -> Self {
        FsiReference {
            skeleton_stress_pa: 10.356e6,   // paper sect. 4.3
            skin_deflection_m: 1.47e-3,     // paper sect. 4.3
            reference_load_factor_g: 1.9,   // assumption: the FSI case's own lift, see limits.yaml
            skin_criterion_fraction: 0.005, // paper sect. 4.3
            skin_criterion_chord_m: 0.40,   // paper sect. 4.3 "400 mm x 0.5 % = 2 mm"
        }
    }
}

/// Settings of the streaming monitor (none of them is in the paper).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MonitorSettings {
    /// Filter applied to `n_z` before the comparison (default `none`).
    pub filter: FilterSpec,
    /// A longer gap between samples restarts the filter \[s\] (default 0.5).
    pub filter_max_gap_s: f64,
    /// `|n_z|` above which the wing carries load, for CRITICAL \[g\] (default 0.5).
    pub carries_load_threshold_g: f64,
    /// Episode end hysteresis \[g\] (default 0: off).
    pub hysteresis_g: f64,
    /// Minimum episode duration \[s\] (default 0: off).
    pub min_duration_s: f64,
    /// Oldest airspeed attached to a sample \[s\] (default 1.0).
    pub airspeed_max_age_s: f64,
}

impl Default for MonitorSettings {
    fn default() -> Self {
        MonitorSettings {
            filter: FilterSpec::None,
            filter_max_gap_s: 0.5,
            carries_load_threshold_g: 0.5,
            hysteresis_g: 0.0,
            min_duration_s: 0.0,
            airspeed_max_age_s: 1.0,
        }
    }
}

/// Settings of the report (bounded memory).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReportSettings {
    /// Events kept in the report's list; all are counted (default 10000).
    pub max_events: usize,
    /// Time buckets kept for the plots, each with its min/max sample (default 2048).
    pub plot_buckets: usize,
}

impl Default for ReportSettings {
    fn default() -> Self {
        ReportSettings {
            max_events: 10_000,
            plot_buckets: 2048,
        }
    }
}

/// The aircraft, for the V-n diagram. Speeds are equivalent airspeeds \[m/s\].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Aircraft {
    /// Total mass \[kg\] (Table 1: 3.01).
    pub mass_kg: f64,
    /// Wing area \[m^2\] (Table 1: 0.40).
    pub wing_area_m2: f64,
    /// Mean chord \[m\] (Table 1: 0.20).
    pub mean_chord_m: f64,
    /// Wingspan \[m\] (Table 1: 2.00).
    pub span_m: f64,
    /// Maximum lift coefficient \[1\] (ours: 1.2).
    pub cl_max: f64,
    /// Minimum (negative) lift coefficient \[1\] (ours: -0.8).
    pub cl_min: f64,
    /// Wing lift-curve slope \[1/rad\] (ours: 2 pi AR / (AR + 2) = 5.236).
    pub lift_curve_slope_per_rad: f64,
    /// Air density the EAS are referred to \[kg/m^3\] (ISA sea level 1.225).
    pub air_density_kgpm3: f64,
    /// Design cruise speed V_C \[m/s EAS\] (ours: 21.16, the FSI case speed, sect. 4.2).
    pub v_c_mps: f64,
    /// Design dive speed V_D \[m/s EAS\] (ours: 1.4 V_C = 29.62).
    pub v_d_mps: f64,
    /// Derived gust velocity at V_C \[m/s EAS\] (14 CFR 23.333: 15.24).
    pub gust_vc_mps: f64,
    /// Derived gust velocity at V_D \[m/s EAS\] (14 CFR 23.333: 7.62).
    pub gust_vd_mps: f64,
}

impl Default for Aircraft {
    fn default() -> Self {
        Aircraft {
            mass_kg: 3.01,      // Table 1
            wing_area_m2: 0.40, // Table 1
            mean_chord_m: 0.20, // Table 1
            span_m: 2.00,       // Table 1
            cl_max: 1.2,
            cl_min: -0.8,
            lift_curve_slope_per_rad: 5.236,
            air_density_kgpm3: 1.225,
            v_c_mps: 21.16, // Ma 0.059 at 320 K, paper sect. 4.2
            v_d_mps: 29.62,
            gust_vc_mps: 15.24,
            gust_vd_mps: 7.62,
        }
    }
}

/// Everything the loads monitor compares against, as read from the limits YAML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Limit load factors and factor of safety.
    pub load_factor: LoadFactorLimits,
    /// Material allowables.
    pub materials: Materials,
    /// FSI reference case and skin criterion.
    pub fsi_reference: FsiReference,
    /// Monitor settings.
    pub monitor: MonitorSettings,
    /// Report settings.
    pub report: ReportSettings,
    /// Aircraft data for the V-n diagram.
    pub aircraft: Aircraft,
}

/// Status of one sample: the values are those of `morphwing_msgs/LoadFactor.status`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Status {
    /// `|n_z|` within the warning fraction of the limit on its side.
    Ok = 0,
    /// Beyond the warning fraction of a limit, within the limit.
    Warning = 1,
    /// Beyond a limit load factor, within the ultimate.
    LimitExceeded = 2,
    /// Beyond an ultimate load factor.
    UltimateExceeded = 3,
}

impl Status {
    /// The `LoadFactor.status` constant (OK=0, WARNING=1, LIMIT_EXCEEDED=2, ULTIMATE_EXCEEDED=3).
    #[must_use]
    pub fn as_u8(self) -> u8 {
        self as u8
    }

    /// The name as in the .msg constants.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "OK",
            Status::Warning => "WARNING",
            Status::LimitExceeded => "LIMIT_EXCEEDED",
            Status::UltimateExceeded => "ULTIMATE_EXCEEDED",
        }
    }
}

/// Which of the three margins is the smallest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MarginKind {
    /// Load factor against the limit on its side.
    Load,
    /// Skeleton stress x factor of safety against the PLA yield.
    Skeleton,
    /// Skin deflection against the 0.5 % chord criterion.
    Skin,
}

/// Structural response and margins of safety at one load factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Margins {
    /// Estimated peak skeleton stress \[Pa\].
    pub skeleton_stress_pa: f64,
    /// Estimated peak skin out-of-plane deflection \[m\].
    pub skin_deflection_m: f64,
    /// Limit on the side of n_z / n_z - 1 \[1\]; `+inf` at n_z = 0.
    pub load: f64,
    /// Skeleton allowable / (stress x factor of safety) - 1 \[1\]; `+inf` at n_z = 0.
    pub skeleton: f64,
    /// Skin allowable / deflection - 1 \[1\]; `+inf` at n_z = 0.
    pub skin: f64,
    /// The smallest of the three \[1\].
    pub min: f64,
    /// Which one is the smallest (ties: load, then skeleton, then skin).
    pub governing: MarginKind,
}

fn margin(allowable: f64, applied: f64) -> f64 {
    if applied == 0.0 {
        f64::INFINITY
    } else {
        allowable / applied - 1.0
    }
}

impl Limits {
    /// The YAML shipped in the crate (`config/limits.yaml`), with every value's source.
    #[must_use]
    pub fn shipped_yaml() -> &'static str {
        include_str!("../config/limits.yaml")
    }

    /// The paper's defaults (identical to [`Limits::shipped_yaml`]; a test keeps them equal).
    #[must_use]
    pub fn paper() -> Self {
        Limits::default()
    }

    /// Reads and validates a limits YAML file. Fields left out take the defaults.
    ///
    /// # Errors
    /// [`Error::Io`] if the file cannot be read; [`Error::LimitsParse`] with file, line, column
    /// and field for bad YAML, unknown fields or wrong types; [`Error::LimitsInvalid`] with file,
    /// line and field for non-physical values.
    pub fn from_yaml_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_yaml_str_at(&text, Some(path))
    }

    /// Parses and validates limits from YAML text (errors carry line numbers but no file).
    ///
    /// # Errors
    /// As [`Limits::from_yaml_file`], without the file name.
    pub fn from_yaml_str(text: &str) -> Result<Self> {
        Self::from_yaml_str_at(text, None)
    }

    fn from_yaml_str_at(text: &str, path: Option<&Path>) -> Result<Self> {
        let origin = |line| Origin {
            path: path.map(Path::to_path_buf),
            line,
        };
        // An empty document (or only comments) means "all defaults".
        let limits: Limits = if text
            .lines()
            .all(|l| l.trim().is_empty() || l.trim_start().starts_with('#'))
        {
            Limits::default()
        } else {
            let de = serde_yaml::Deserializer::from_str(text);
            serde_path_to_error::deserialize(de).map_err(|e| {
                let field = e.path().to_string();
                let inner = e.inner();
                let serde_loc = inner.location().map(|l| (l.line(), l.column()));
                // serde_yaml places errors raised inside a value (a bad filter spelling) at the
                // enclosing mapping; the field's own line is more useful when it can be found.
                let (line, column) = match (yaml_field_line(text, &field), serde_loc) {
                    (Some(fl), Some((sl, sc))) if fl == sl => (Some(sl), sc),
                    (Some(fl), _) => (Some(fl), 0),
                    (None, Some((sl, sc))) => (Some(sl), sc),
                    (None, None) => (None, 0),
                };
                let mut message = inner.to_string();
                if let Some(i) = message.rfind(" at line ") {
                    message.truncate(i);
                }
                // serde_yaml prefixes the path of the enclosing mapping; the field says it.
                let parent = field.rsplit_once('.').map_or("", |(p, _)| p);
                for prefix in [field.as_str(), parent] {
                    if !prefix.is_empty()
                        && let Some(rest) = message.strip_prefix(&format!("{prefix}: "))
                    {
                        message = rest.to_string();
                        break;
                    }
                }
                Error::LimitsParse {
                    origin: origin(line),
                    column,
                    field,
                    message,
                }
            })?
        };
        limits.validate().map_err(|e| match e {
            Error::LimitsInvalid {
                field,
                value,
                reason,
                ..
            } => Error::LimitsInvalid {
                origin: origin(yaml_field_line(text, &field)),
                field,
                value,
                reason,
            },
            other => other,
        })?;
        Ok(limits)
    }

    /// Checks that every value is physical.
    ///
    /// # Errors
    /// [`Error::LimitsInvalid`] naming the first bad field (dotted path), its value and why.
    pub fn validate(&self) -> Result<()> {
        fn bad(field: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Error {
            Error::LimitsInvalid {
                origin: Origin {
                    path: None,
                    line: None,
                    // The YAML readers fill in file and line.
                },
                field: field.to_string(),
                value: value.to_string(),
                reason: reason.into(),
            }
        }
        let positive = |field: &str, v: f64| -> Result<()> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(field, v, "must be a positive finite number"))
            }
        };
        let non_negative = |field: &str, v: f64| -> Result<()> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(bad(field, v, "must be zero or a positive finite number"))
            }
        };
        let lf = &self.load_factor;
        positive("load_factor.limit_positive_g", lf.limit_positive_g)?;
        if !(lf.limit_negative_g.is_finite() && lf.limit_negative_g < 0.0) {
            return Err(bad(
                "load_factor.limit_negative_g",
                lf.limit_negative_g,
                "the negative limit load factor must be a finite number below 0 (paper: -1.0)",
            ));
        }
        if !(lf.factor_of_safety.is_finite() && lf.factor_of_safety >= 1.0) {
            return Err(bad(
                "load_factor.factor_of_safety",
                lf.factor_of_safety,
                "must be at least 1 (ultimate load cannot be below the limit load)",
            ));
        }
        if !(lf.warning_fraction.is_finite()
            && lf.warning_fraction > 0.0
            && lf.warning_fraction <= 1.0)
        {
            return Err(bad(
                "load_factor.warning_fraction",
                lf.warning_fraction,
                "must be in (0, 1]",
            ));
        }
        let m = &self.materials;
        positive("materials.skeleton_yield_pa", m.skeleton_yield_pa)?;
        positive("materials.bearing_yield_pa", m.bearing_yield_pa)?;
        positive("materials.skin_yield_pa", m.skin_yield_pa)?;
        let f = &self.fsi_reference;
        positive("fsi_reference.skeleton_stress_pa", f.skeleton_stress_pa)?;
        positive("fsi_reference.skin_deflection_m", f.skin_deflection_m)?;
        positive(
            "fsi_reference.reference_load_factor_g",
            f.reference_load_factor_g,
        )?;
        if !(f.skin_criterion_fraction.is_finite()
            && f.skin_criterion_fraction > 0.0
            && f.skin_criterion_fraction < 1.0)
        {
            return Err(bad(
                "fsi_reference.skin_criterion_fraction",
                f.skin_criterion_fraction,
                "must be in (0, 1) (a fraction of the chord; paper: 0.005)",
            ));
        }
        positive(
            "fsi_reference.skin_criterion_chord_m",
            f.skin_criterion_chord_m,
        )?;
        let mo = &self.monitor;
        positive("monitor.filter_max_gap_s", mo.filter_max_gap_s)?;
        non_negative(
            "monitor.carries_load_threshold_g",
            mo.carries_load_threshold_g,
        )?;
        non_negative("monitor.hysteresis_g", mo.hysteresis_g)?;
        let smallest = self
            .warning_positive_g()
            .min(-self.warning_negative_g())
            .min(if mo.carries_load_threshold_g > 0.0 {
                mo.carries_load_threshold_g
            } else {
                f64::INFINITY
            });
        if mo.hysteresis_g > 0.0 && mo.hysteresis_g >= smallest {
            return Err(bad(
                "monitor.hysteresis_g",
                mo.hysteresis_g,
                format!(
                    "must be below the smallest threshold ({smallest} g), or episodes could \
                     never end"
                ),
            ));
        }
        non_negative("monitor.min_duration_s", mo.min_duration_s)?;
        positive("monitor.airspeed_max_age_s", mo.airspeed_max_age_s)?;
        if self.report.max_events == 0 {
            return Err(bad("report.max_events", 0, "must be at least 1"));
        }
        if self.report.plot_buckets < 2 {
            return Err(bad(
                "report.plot_buckets",
                self.report.plot_buckets,
                "must be at least 2",
            ));
        }
        let a = &self.aircraft;
        positive("aircraft.mass_kg", a.mass_kg)?;
        positive("aircraft.wing_area_m2", a.wing_area_m2)?;
        positive("aircraft.mean_chord_m", a.mean_chord_m)?;
        positive("aircraft.span_m", a.span_m)?;
        positive("aircraft.cl_max", a.cl_max)?;
        if !(a.cl_min.is_finite() && a.cl_min < 0.0) {
            return Err(bad(
                "aircraft.cl_min",
                a.cl_min,
                "the negative maximum lift coefficient must be a finite number below 0",
            ));
        }
        positive(
            "aircraft.lift_curve_slope_per_rad",
            a.lift_curve_slope_per_rad,
        )?;
        positive("aircraft.air_density_kgpm3", a.air_density_kgpm3)?;
        positive("aircraft.v_c_mps", a.v_c_mps)?;
        let v_s1 = crate::vn::stall_speed_mps(a, a.cl_max);
        if a.v_c_mps <= v_s1 {
            return Err(bad(
                "aircraft.v_c_mps",
                a.v_c_mps,
                format!("the cruise speed must be above the 1 g stall speed V_S1 = {v_s1:.2} m/s"),
            ));
        }
        if !(a.v_d_mps.is_finite() && a.v_d_mps > a.v_c_mps) {
            return Err(bad(
                "aircraft.v_d_mps",
                a.v_d_mps,
                format!(
                    "the dive speed must be above the cruise speed V_C = {} m/s",
                    a.v_c_mps
                ),
            ));
        }
        non_negative("aircraft.gust_vc_mps", a.gust_vc_mps)?;
        non_negative("aircraft.gust_vd_mps", a.gust_vd_mps)?;
        Ok(())
    }

    /// Positive ultimate load factor \[g\]: limit x factor of safety.
    #[must_use]
    pub fn ultimate_positive_g(&self) -> f64 {
        self.load_factor.limit_positive_g * self.load_factor.factor_of_safety
    }

    /// Negative ultimate load factor \[g\] (negative).
    #[must_use]
    pub fn ultimate_negative_g(&self) -> f64 {
        self.load_factor.limit_negative_g * self.load_factor.factor_of_safety
    }

    /// Positive warning threshold \[g\]: warning fraction x positive limit.
    #[must_use]
    pub fn warning_positive_g(&self) -> f64 {
        self.load_factor.limit_positive_g * self.load_factor.warning_fraction
    }

    /// Negative warning threshold \[g\] (negative).
    #[must_use]
    pub fn warning_negative_g(&self) -> f64 {
        self.load_factor.limit_negative_g * self.load_factor.warning_fraction
    }

    /// Skeleton allowable stress \[Pa\]: the PLA yield strength.
    #[must_use]
    pub fn skeleton_allowable_pa(&self) -> f64 {
        self.materials.skeleton_yield_pa
    }

    /// Skin deflection allowable \[m\]: criterion fraction x criterion chord.
    #[must_use]
    pub fn skin_deflection_allowable_m(&self) -> f64 {
        self.fsi_reference.skin_criterion_fraction * self.fsi_reference.skin_criterion_chord_m
    }

    /// Estimated peak skeleton stress at load factor `n_z` \[g\] -> \[Pa\] (linear in |n_z|).
    #[must_use]
    pub fn skeleton_stress_pa(&self, n_z: f64) -> f64 {
        let f = &self.fsi_reference;
        f.skeleton_stress_pa * n_z.abs() / f.reference_load_factor_g
    }

    /// Estimated peak skin deflection at load factor `n_z` \[g\] -> \[m\] (linear in |n_z|).
    #[must_use]
    pub fn skin_deflection_m(&self, n_z: f64) -> f64 {
        let f = &self.fsi_reference;
        f.skin_deflection_m * n_z.abs() / f.reference_load_factor_g
    }

    /// Response and margins of safety at load factor `n_z` \[g\].
    #[must_use]
    pub fn margins(&self, n_z: f64) -> Margins {
        let stress = self.skeleton_stress_pa(n_z);
        let deflection = self.skin_deflection_m(n_z);
        let load = if n_z > 0.0 {
            margin(self.load_factor.limit_positive_g, n_z)
        } else if n_z < 0.0 {
            margin(self.load_factor.limit_negative_g, n_z)
        } else {
            f64::INFINITY
        };
        let skeleton = margin(
            self.skeleton_allowable_pa(),
            stress * self.load_factor.factor_of_safety,
        );
        let skin = margin(self.skin_deflection_allowable_m(), deflection);
        let (min, governing) = [
            (load, MarginKind::Load),
            (skeleton, MarginKind::Skeleton),
            (skin, MarginKind::Skin),
        ]
        .into_iter()
        .fold((f64::INFINITY, MarginKind::Load), |acc, x| {
            if x.0 < acc.0 { x } else { acc }
        });
        Margins {
            skeleton_stress_pa: stress,
            skin_deflection_m: deflection,
            load,
            skeleton,
            skin,
            min,
            governing,
        }
    }

    /// Status of load factor `n_z` \[g\]. "Beyond" is strict and allows for the float32
    /// rounding of the telemetry ([`beyond`]): `n_z` equal to a threshold is within.
    #[must_use]
    pub fn status(&self, n_z: f64) -> Status {
        let lf = &self.load_factor;
        if beyond(n_z, self.ultimate_positive_g()) || beyond(n_z, self.ultimate_negative_g()) {
            Status::UltimateExceeded
        } else if beyond(n_z, lf.limit_positive_g) || beyond(n_z, lf.limit_negative_g) {
            Status::LimitExceeded
        } else if beyond(n_z, self.warning_positive_g()) || beyond(n_z, self.warning_negative_g()) {
            Status::Warning
        } else {
            Status::Ok
        }
    }

    /// The limits as YAML (without the shipped file's comments).
    ///
    /// # Errors
    /// Never in practice; the serializer's error is passed on.
    pub fn to_yaml(&self) -> std::result::Result<String, serde_yaml::Error> {
        serde_yaml::to_string(self)
    }
}

/// Relative tolerance of every threshold comparison: 2^-23, the float32 machine epsilon.
///
/// MAVLink carries accelerations as float32 (HIGHRES_IMU, SCALED_IMU via the bridge, the ROS
/// messages made from them), which rounds a value by up to half of that: a manoeuvre flown
/// exactly to -1 g arrives as -9.806650161743164 m/s^2, i.e. -1.0000000165 g. Without the
/// tolerance that sample would "exceed" the -1 g limit by 1.6e-8 g. 2^-23 of a threshold is
/// 0.3 micro-g at 2.5 g, far below any accelerometer's resolution, so nothing measurable is
/// hidden by it.
pub const THRESHOLD_TOLERANCE: f64 = f32::EPSILON as f64;

/// The effective value of threshold `threshold_g` \[g\] (signed): moved outwards (away from
/// 0 g) by [`THRESHOLD_TOLERANCE`] of itself.
#[must_use]
pub fn effective_threshold(threshold_g: f64) -> f64 {
    threshold_g * (1.0 + THRESHOLD_TOLERANCE)
}

/// Whether `n_z` \[g\] is beyond the signed threshold `threshold_g` \[g\]: above a positive
/// one, below a negative one (0 g: above), strictly and by more than the float32 rounding of
/// the telemetry ([`THRESHOLD_TOLERANCE`]).
#[must_use]
pub fn beyond(n_z: f64, threshold_g: f64) -> bool {
    let t = effective_threshold(threshold_g);
    if threshold_g >= 0.0 { n_z > t } else { n_z < t }
}

/// 1-based line of the field at dotted `path` (`a.b.c`) in block-style YAML `text`.
fn yaml_field_line(text: &str, path: &str) -> Option<usize> {
    let want: Vec<&str> = path.split('.').filter(|s| !s.is_empty()).collect();
    if want.is_empty() {
        return None;
    }
    let mut stack: Vec<(usize, String)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let trimmed = raw.trim_start();
        if trimmed.is_empty() || trimmed.starts_with('#') || trimmed.starts_with("---") {
            continue;
        }
        let indent = raw.len() - trimmed.len();
        let Some((key, _)) = trimmed.split_once(':') else {
            continue;
        };
        let key = key.trim().trim_matches(|c| c == '"' || c == '\'');
        while stack.last().is_some_and(|(ind, _)| *ind >= indent) {
            stack.pop();
        }
        stack.push((indent, key.to_string()));
        if stack.len() == want.len() && stack.iter().zip(&want).all(|((_, k), w)| k == w) {
            return Some(i + 1);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_yaml_is_the_paper_defaults() {
        let shipped = Limits::from_yaml_str(Limits::shipped_yaml()).unwrap();
        assert_eq!(shipped, Limits::paper());
        Limits::paper().validate().unwrap();
    }

    #[test]
    fn derived_thresholds() {
        let l = Limits::paper();
        assert_eq!(l.ultimate_positive_g(), 3.75);
        assert_eq!(l.ultimate_negative_g(), -1.5);
        assert_eq!(l.warning_positive_g(), 2.25);
        assert_eq!(l.warning_negative_g(), -0.9);
        assert!((l.skin_deflection_allowable_m() - 2.0e-3).abs() < 1e-18);
    }

    /// Margins by hand at 2.5 g (the paper's overload test point), n_ref = 1.9:
    /// load 2.5/2.5 - 1 = 0; stress 2.5 x 10.356 / 1.9 = 13.626316 MPa, skeleton
    /// 60 / (13.626316 x 1.5) - 1 = 1.935496; deflection 2.5 x 1.47 / 1.9 = 1.934211 mm, skin
    /// 2 / 1.934211 - 1 = 0.034014. The load margin (0) governs.
    #[test]
    fn margins_by_hand() {
        let l = Limits::paper();
        let m = l.margins(2.5);
        assert!((m.skeleton_stress_pa - 2.5 * 10.356e6 / 1.9).abs() < 1e-6);
        assert!((m.skeleton_stress_pa - 13.626316e6).abs() < 1.0);
        assert!((m.skin_deflection_m - 2.5 * 1.47e-3 / 1.9).abs() < 1e-15);
        assert_eq!(m.load, 0.0);
        assert!((m.skeleton - (60.0 / (13.626316 * 1.5) - 1.0)).abs() < 1e-6);
        assert!((m.skeleton - 1.935496).abs() < 1e-6);
        assert!((m.skin - 0.034014).abs() < 1e-6);
        assert_eq!(m.governing, MarginKind::Load);
        assert_eq!(m.min, 0.0);
        // 2.8 g (the exceedance test): the skin passes its criterion first.
        let m = l.margins(2.8);
        assert!((m.skin - (2.0 / (2.8 * 1.47 / 1.9) - 1.0)).abs() < 1e-12);
        assert!(m.skin < 0.0 && m.load < 0.0);
        // -0.8 g: load margin -1 / -0.8 - 1 = 0.25; stress 0.8 x 10.356 / 1.9 = 4.360421 MPa.
        let m = l.margins(-0.8);
        assert!((m.load - 0.25).abs() < 1e-15);
        assert!((m.skeleton_stress_pa - 4.360421e6).abs() < 1.0);
        // 0 g: nothing applied, every margin infinite.
        let m = l.margins(0.0);
        assert!(m.load.is_infinite() && m.skeleton.is_infinite() && m.skin.is_infinite());
        // With the Table 1 chord (0.20 m) the allowable is 1.0 mm: 1 g gives 0.773684 mm.
        let mut t1 = Limits::paper();
        t1.fsi_reference.skin_criterion_chord_m = 0.20;
        assert!((t1.margins(1.0).skin - (1.0 / (1.47 / 1.9) - 1.0)).abs() < 1e-12);
        // And with n_ref = 1 (level-flight reading) the skin fails already at 1.36 g.
        let mut lvl = Limits::paper();
        lvl.fsi_reference.reference_load_factor_g = 1.0;
        assert!(lvl.margins(1.37).skin < 0.0 && lvl.margins(1.35).skin > 0.0);
    }

    #[test]
    fn status_thresholds_are_strict() {
        let l = Limits::paper();
        assert_eq!(l.status(1.0), Status::Ok);
        assert_eq!(l.status(2.25), Status::Ok);
        assert_eq!(l.status(2.250001), Status::Warning);
        assert_eq!(l.status(2.5), Status::Warning);
        assert_eq!(l.status(2.51), Status::LimitExceeded);
        assert_eq!(l.status(3.75), Status::LimitExceeded);
        assert_eq!(l.status(3.76), Status::UltimateExceeded);
        assert_eq!(l.status(-0.9), Status::Ok);
        assert_eq!(l.status(-0.95), Status::Warning);
        assert_eq!(l.status(-1.0), Status::Warning);
        assert_eq!(l.status(-1.2), Status::LimitExceeded);
        assert_eq!(l.status(-1.6), Status::UltimateExceeded);
    }

    #[test]
    fn float32_rounding_of_a_limit_is_not_beyond_it() {
        let l = Limits::paper();
        // What float32 telemetry makes of exactly -1 g and +2.5 g (m/s^2 as f32, then / g0).
        let g0 = crate::G0;
        let n_neg = f64::from((-g0) as f32) / g0;
        let n_pos = f64::from((2.5 * g0) as f32) / g0;
        let n_warn = f64::from((2.25 * g0) as f32) / g0;
        assert!(n_neg < -1.0, "{n_neg}");
        assert_eq!(l.status(n_neg), Status::Warning);
        assert_eq!(l.status(n_pos), Status::Warning);
        assert_eq!(l.status(n_warn), Status::Ok);
        assert!(!beyond(n_neg, -1.0) && beyond(-1.000001, -1.0));
        assert!(!beyond(2.5, 2.5) && beyond(2.500001, 2.5));
        assert!(beyond(1e-9, 0.0) && !beyond(0.0, 0.0));
    }

    #[test]
    fn partial_yaml_takes_defaults() {
        let l = Limits::from_yaml_str("load_factor:\n  limit_positive_g: 3.8\n").unwrap();
        assert_eq!(l.load_factor.limit_positive_g, 3.8);
        assert_eq!(l.load_factor.limit_negative_g, -1.0);
        assert_eq!(l.aircraft, Aircraft::default());
        assert_eq!(
            Limits::from_yaml_str("# nothing\n").unwrap(),
            Limits::paper()
        );
    }

    #[test]
    fn yaml_type_error_names_field_and_line() {
        let text = "load_factor:\n  limit_positive_g: 2.5\n  factor_of_safety: lots\n";
        let e = Limits::from_yaml_str(text).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("line 3"), "{s}");
        assert!(s.contains("load_factor.factor_of_safety"), "{s}");
    }

    #[test]
    fn yaml_unknown_field_names_field_and_line() {
        let text = "aircraft:\n  mass_kg: 3.01\n  wing_aera_m2: 0.4\n";
        let e = Limits::from_yaml_str(text).unwrap_err();
        let s = e.to_string();
        assert!(s.contains("line 3"), "{s}");
        assert!(s.contains("wing_aera_m2"), "{s}");
    }

    #[test]
    fn bad_filter_in_yaml_names_field_and_line() {
        let text = "monitor:\n  hysteresis_g: 0.0\n  filter: lowpass:-2\n";
        let s = Limits::from_yaml_str(text).unwrap_err().to_string();
        assert!(s.contains("monitor.filter") && s.contains("line 3"), "{s}");
    }

    #[test]
    fn non_physical_value_names_field_and_line() {
        let text = "# limits\nload_factor:\n  limit_positive_g: 2.5\n  limit_negative_g: 1.0\n";
        let e = Limits::from_yaml_str(text).unwrap_err();
        match &e {
            Error::LimitsInvalid { origin, field, .. } => {
                assert_eq!(field, "load_factor.limit_negative_g");
                assert_eq!(origin.line, Some(4));
            }
            other => panic!("unexpected {other}"),
        }
        let text = "aircraft:\n  v_c_mps: 8.0\n";
        let s = Limits::from_yaml_str(text).unwrap_err().to_string();
        assert!(
            s.contains("aircraft.v_c_mps") && s.contains("V_S1 = 10.02"),
            "{s}"
        );
        assert!(s.contains("line 2"), "{s}");
    }

    #[test]
    fn bad_yaml_syntax_gives_line() {
        let text = "load_factor:\n  limit_positive_g: [2.5\n";
        let s = Limits::from_yaml_str(text).unwrap_err().to_string();
        assert!(s.contains("line"), "{s}");
    }

    #[test]
    fn file_errors_name_the_file() {
        let dir = std::env::temp_dir().join(format!("mw-loads-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("limits.yaml");
        std::fs::write(&p, "materials:\n  skin_yield_pa: -5\n").unwrap();
        let s = Limits::from_yaml_file(&p).unwrap_err().to_string();
        assert!(
            s.contains("limits.yaml:2") && s.contains("materials.skin_yield_pa"),
            "{s}"
        );
        let s = Limits::from_yaml_file(dir.join("missing.yaml"))
            .unwrap_err()
            .to_string();
        assert!(s.contains("missing.yaml"), "{s}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

//! The flight profile: the aircraft, its environment and the list of steps the simulated UAV flies.
//!
//! A profile is a YAML file. Every field has a default (documented on the field, with its source)
//! except the list of `steps`. Field names carry their unit (`_m`, `_s`, `_m_s`, `_deg`, `_g_s`,
//! `_kg`, `_n`, ...); angles are written in degrees in the file because that is how flight-test
//! engineers write them, and are converted to radians on load. Load factors (`n_z`) are in g.
//!
//! Each step is a single-key map naming the step type, for example
//!
//! ```yaml
//! steps:
//!   - idle: { duration_s: 2.0 }
//!   - arm
//!   - takeoff: { heading_deg: 90, rotate_airspeed_m_s: 14 }
//!   - pull_up: { n_z: 2.5, hold_s: 1.0 }
//! ```
//!
//! Errors name the file, the line and column and the field (`steps[7].pull_up.n_z`).

use serde::{Deserialize, Deserializer, Serialize};
use std::path::Path;

/// The profile shipped as `profiles/default.yaml`: the whole flight test of paper section 5.
pub const DEFAULT_PROFILE_YAML: &str = include_str!("../profiles/default.yaml");
/// The profile shipped as `profiles/exceedance.yaml`: the default flight with a +2.8 g pull-up.
pub const EXCEEDANCE_PROFILE_YAML: &str = include_str!("../profiles/exceedance.yaml");
/// The profile shipped as `profiles/gusts.yaml`: the default flight with discrete gusts and noise.
pub const GUSTS_PROFILE_YAML: &str = include_str!("../profiles/gusts.yaml");
/// The profile shipped as `profiles/commanded.yaml`: the default flight with the release on
/// command (the vehicle loiters at the release step until MAV_CMD_DO_GRIPPER).
pub const COMMANDED_PROFILE_YAML: &str = include_str!("../profiles/commanded.yaml");
/// The profile shipped as `profiles/short.yaml`: the release, +2.5 g and -1 g of the default
/// flight without the route and with a straight-in landing (about 78 s; the sample bag's flight).
pub const SHORT_PROFILE_YAML: &str = include_str!("../profiles/short.yaml");

/// A profile that could not be read, parsed or validated.
#[derive(Debug, thiserror::Error)]
pub enum ProfileError {
    /// The file could not be read.
    #[error("{file}: cannot read the profile: {source}")]
    Io {
        /// The file.
        file: String,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The YAML is malformed, a field is unknown, missing, of the wrong type or out of range.
    #[error("{file}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// Line, 1-based (0 when the parser gave no position).
        line: usize,
        /// Column, 1-based (0 when the parser gave no position).
        column: usize,
        /// What is wrong, naming the field path (for example `steps[3].pull_up.n_z`).
        message: String,
    },
    /// The profile parsed but is inconsistent (checks across fields or against the aircraft).
    #[error("{file}:{line}: {field}: {message}")]
    Invalid {
        /// The file.
        file: String,
        /// Line of the offending step or section, 1-based (0 when unknown).
        line: usize,
        /// The field path, for example `steps[5].release.release_after_s`.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// A complete flight profile.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Short name, shown in logs and STATUSTEXT.
    #[serde(default)]
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The aircraft (paper Table 1 and the aerodynamic model).
    #[serde(default)]
    pub aircraft: AircraftConfig,
    /// The morphing wing tip segments as the flight model sees them.
    #[serde(default)]
    pub wing: WingConfig,
    /// Home, atmosphere, wind and gusts.
    #[serde(default)]
    pub environment: EnvironmentConfig,
    /// Sensor noise.
    #[serde(default)]
    pub sensors: SensorConfig,
    /// The flight battery.
    #[serde(default)]
    pub battery: BatteryConfig,
    /// The autopilot's limits and gains.
    #[serde(default)]
    pub autopilot: AutopilotConfig,
    /// The integration.
    #[serde(default)]
    pub simulation: SimulationConfig,
    /// What to fly, in order (each a single-key map `- step_type: { ... }`, or a bare
    /// `- arm` / `- disarm`).
    #[serde(with = "serde_yaml::with::singleton_map_recursive")]
    pub steps: Vec<Step>,
}

/// The aircraft: mass and geometry from paper Table 1 (section 2.5), aerodynamics and propulsion
/// defaults chosen for a 3 kg, 2 m electric UAV (each with its reasoning).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AircraftConfig {
    /// Take-off mass, kg. Paper Table 1: 3.01 kg.
    #[serde(deserialize_with = "positive")]
    pub mass_kg: f64,
    /// Wing span with the wing tips deployed, m. Paper Table 1: 2.00 m.
    #[serde(deserialize_with = "positive")]
    pub span_m: f64,
    /// Wing area with the wing tips deployed, m^2. Paper Table 1: 0.40 m^2.
    #[serde(deserialize_with = "positive")]
    pub area_m2: f64,
    /// Wing chord, m. Paper Table 1: 0.20 m (rectangular wing: 2.00 m x 0.20 m = 0.40 m^2).
    #[serde(deserialize_with = "positive")]
    pub chord_m: f64,
    /// Maximum lift coefficient of the whole wing. 1.2: a thick, unflapped low-Reynolds-number
    /// section (the morphing mechanism needs a thick airfoil, paper section 6) reaches a 2-D
    /// c_l,max of about 1.3-1.4 at Re ~ 3e5; the finite wing loses about 10 %. Shared with the
    /// loads engineer's V-n diagram.
    pub cl_max: f64,
    /// Minimum (negative-stall) lift coefficient. -0.8: a cambered section stalls earlier at
    /// negative incidence; -0.6 to -0.9 is typical. Shared with the V-n diagram.
    pub cl_min: f64,
    /// 2-D lift-curve slope of the section, 1/rad. 5.7 = 0.9 x 2 pi (thin-airfoil theory with the
    /// usual thickness/viscous reduction). The finite-wing slope follows from the aspect ratio
    /// (Helmholtz: a = a0 / (1 + a0 / (pi e AR))).
    #[serde(deserialize_with = "positive")]
    pub airfoil_lift_slope_per_rad: f64,
    /// Zero-lift angle of attack, deg. -2: a moderately cambered section.
    pub zero_lift_aoa_deg: f64,
    /// Oswald span efficiency. 0.8: Raymer's typical value for straight wings of AR 6-10.
    #[serde(deserialize_with = "positive")]
    pub oswald_efficiency: f64,
    /// Zero-lift drag coefficient (whole aircraft, referred to the deployed area). 0.030: small
    /// fixed-gear UAVs with a 1.58 m fuselage (Table 1) sit at 0.025-0.040.
    #[serde(deserialize_with = "non_negative")]
    pub cd0: f64,
    /// Static thrust at full throttle, N. 18 N: thrust-to-weight 0.61, enough for a take-off run
    /// from the ground (the paper's ground run, section 5) with margin.
    #[serde(deserialize_with = "positive")]
    pub static_thrust_n: f64,
    /// Airspeed at which the propeller thrust falls to zero, m/s (linear thrust lapse
    /// T = throttle T_static (1 - V / V_0)). 40 m/s: a typical 12x6 propeller at ~8000 rpm.
    #[serde(deserialize_with = "positive")]
    pub thrust_zero_airspeed_m_s: f64,
    /// Vertical landing-gear stiffness, N/m. 680 N/m: a natural frequency of 15 rad/s for 3 kg,
    /// 4.3 cm static compression (sprung wire gear of a UAV of this size).
    #[serde(deserialize_with = "positive")]
    pub gear_stiffness_n_m: f64,
    /// Vertical landing-gear damping, N s/m. 63: damping ratio 0.7 with the stiffness above.
    #[serde(deserialize_with = "non_negative")]
    pub gear_damping_n_s_m: f64,
    /// Lateral tyre damping, N s/m: resists sideways rolling (capped by the friction limit).
    #[serde(deserialize_with = "non_negative")]
    pub gear_side_damping_n_s_m: f64,
    /// Rolling friction coefficient on the runway. 0.04: small wheels on a hard surface.
    #[serde(deserialize_with = "non_negative")]
    pub rolling_friction: f64,
    /// Braking friction coefficient during the landing roll-out. 0.3.
    #[serde(deserialize_with = "non_negative")]
    pub brake_friction: f64,
}

impl Default for AircraftConfig {
    fn default() -> Self {
        Self {
            mass_kg: 3.01, // paper Table 1
            span_m: 2.00,  // paper Table 1
            area_m2: 0.40, // paper Table 1
            chord_m: 0.20, // paper Table 1
            cl_max: 1.2,   // see the field doc
            cl_min: -0.8,  // see the field doc
            airfoil_lift_slope_per_rad: 5.7,
            zero_lift_aoa_deg: -2.0,
            oswald_efficiency: 0.8,
            cd0: 0.030,
            static_thrust_n: 18.0,
            thrust_zero_airspeed_m_s: 40.0,
            gear_stiffness_n_m: 680.0,
            gear_damping_n_s_m: 63.0,
            gear_side_damping_n_s_m: 300.0,
            rolling_friction: 0.04,
            brake_friction: 0.3,
        }
    }
}

/// The morphing wing-tip segments as the flight model needs them (span and area); the unit
/// dynamics and locking are the wing model's (crate `morphwing_wing`).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WingConfig {
    /// Morphing units in each wing-tip segment. Paper section 2.1 / Figure 5: five units
    /// (assumed: one such segment at each tip).
    pub units_per_side: u32,
    /// Rib spacing of a fully folded unit, m. Paper section 2.1: 66 mm.
    #[serde(deserialize_with = "positive")]
    pub folded_rib_spacing_m: f64,
    /// Rib spacing of a fully expanded unit, m. Paper section 2.1: 144 mm.
    #[serde(deserialize_with = "positive")]
    pub expanded_rib_spacing_m: f64,
    /// Time from the dragrope release to full span in the flight model, s. 0.5 s: paper section
    /// 3.2 gives 0.396 s for the root unit of a three-unit wing, the time growing with the number
    /// of units; the flight model ramps the span linearly over this time (the unit-by-unit
    /// deployment is the wing model's).
    #[serde(deserialize_with = "positive")]
    pub deploy_time_s: f64,
    /// Whether the flight starts with the wing tips stowed (folded, dragrope holding). The
    /// flight test releases them in flight.
    pub start_stowed: bool,
}

impl Default for WingConfig {
    fn default() -> Self {
        Self {
            units_per_side: 5,             // paper section 2.1, Figure 5
            folded_rib_spacing_m: 0.066,   // paper section 2.1
            expanded_rib_spacing_m: 0.144, // paper section 2.1
            deploy_time_s: 0.5,
            start_stowed: true,
        }
    }
}

/// Home, atmosphere, wind and gusts.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvironmentConfig {
    /// Home latitude, deg (WGS-84). Default: ArduPilot SITL's default field (CMAC), so that
    /// ground-station maps show the vehicle where users expect a simulator.
    pub home_lat_deg: f64,
    /// Home longitude, deg (WGS-84). Default: ArduPilot SITL's CMAC.
    pub home_lon_deg: f64,
    /// Home (runway) altitude above mean sea level, m. 0: the Earth sea-level ISA that the V-n
    /// diagram of the loads engineer also uses (rho0 = 1.225 kg/m^3).
    pub home_alt_amsl_m: f64,
    /// ISA temperature offset, K (an ISA+dT day).
    pub temperature_offset_k: f64,
    /// Steady wind, m/s, world ENU, the velocity of the air (a wind *from* the west is +east).
    pub wind_enu_m_s: [f64; 3],
    /// Discrete gusts.
    pub gusts: Vec<Gust>,
    /// Earth magnetic field at home, gauss, NED. Default: WMM at the default home rounded
    /// (0.575 G, inclination -66 deg, declination +12 deg).
    pub magnetic_field_ned_gauss: [f64; 3],
}

impl Default for EnvironmentConfig {
    fn default() -> Self {
        Self {
            home_lat_deg: -35.363_262,
            home_lon_deg: 149.165_237,
            home_alt_amsl_m: 0.0,
            temperature_offset_k: 0.0,
            wind_enu_m_s: [0.0; 3],
            gusts: Vec::new(),
            magnetic_field_ned_gauss: [0.229, 0.049, -0.525],
        }
    }
}

/// A discrete gust.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gust {
    /// Start, s of flight time (from the first step).
    #[serde(deserialize_with = "non_negative")]
    pub start_s: f64,
    /// Duration, s (for a 1-cosine gust of gradient distance H flown at V: 2 H / V).
    #[serde(deserialize_with = "positive")]
    pub duration_s: f64,
    /// Peak gust velocity, m/s, world ENU (velocity of the air; +up is an up-gust).
    pub amplitude_enu_m_s: [f64; 3],
    /// Shape in time.
    #[serde(default)]
    pub shape: GustShape,
}

/// Gust shapes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GustShape {
    /// U(t) = U_peak / 2 (1 - cos(2 pi t / duration)), the certification gust shape.
    #[default]
    OneMinusCosine,
}

/// Sensor noise. All standard deviations are of white Gaussian noise per sample.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Add noise to the sensors (off by default so that the flight-test load factors are exact).
    pub noise: bool,
    /// Accelerometer noise, m/s^2. 0.05: MEMS IMU plus airframe vibration on a small electric UAV.
    #[serde(deserialize_with = "non_negative")]
    pub accel_noise_m_s2: f64,
    /// Gyro noise, rad/s. 0.003 (0.17 deg/s).
    #[serde(deserialize_with = "non_negative")]
    pub gyro_noise_rad_s: f64,
    /// Magnetometer noise, gauss. 0.002.
    #[serde(deserialize_with = "non_negative")]
    pub mag_noise_gauss: f64,
    /// Static-pressure noise, Pa. 2 Pa (about 0.17 m).
    #[serde(deserialize_with = "non_negative")]
    pub baro_noise_pa: f64,
    /// Pitot differential-pressure noise, Pa. 1 Pa.
    #[serde(deserialize_with = "non_negative")]
    pub diff_pressure_noise_pa: f64,
    /// GNSS horizontal and vertical position noise, m. 0.3.
    #[serde(deserialize_with = "non_negative")]
    pub gps_position_noise_m: f64,
    /// GNSS velocity noise, m/s. 0.05.
    #[serde(deserialize_with = "non_negative")]
    pub gps_velocity_noise_m_s: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            noise: false,
            accel_noise_m_s2: 0.05,
            gyro_noise_rad_s: 0.003,
            mag_noise_gauss: 0.002,
            baro_noise_pa: 2.0,
            diff_pressure_noise_pa: 1.0,
            gps_position_noise_m: 0.3,
            gps_velocity_noise_m_s: 0.05,
        }
    }
}

/// The flight battery (a LiPo pack, linear open-circuit voltage with state of charge).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BatteryConfig {
    /// Cells in series. 4 (4S LiPo, usual for a 3 kg electric UAV).
    pub cells: u32,
    /// Capacity, mAh. 5000.
    #[serde(deserialize_with = "positive")]
    pub capacity_mah: f64,
    /// Open-circuit cell voltage when full, V. 4.2 (LiPo).
    #[serde(deserialize_with = "positive")]
    pub full_cell_voltage_v: f64,
    /// Open-circuit cell voltage when empty, V. 3.5 (LiPo, usable end).
    #[serde(deserialize_with = "positive")]
    pub empty_cell_voltage_v: f64,
    /// Pack internal resistance, ohm. 0.04.
    #[serde(deserialize_with = "non_negative")]
    pub internal_resistance_ohm: f64,
    /// Current with the motor stopped (avionics, servos), A. 0.6.
    #[serde(deserialize_with = "non_negative")]
    pub idle_current_a: f64,
    /// Motor current at full throttle, A (current = idle + max throttle^1.5). 35.
    #[serde(deserialize_with = "non_negative")]
    pub max_current_a: f64,
}

impl Default for BatteryConfig {
    fn default() -> Self {
        Self {
            cells: 4,
            capacity_mah: 5000.0,
            full_cell_voltage_v: 4.2,
            empty_cell_voltage_v: 3.5,
            internal_resistance_ohm: 0.04,
            idle_current_a: 0.6,
            max_current_a: 35.0,
        }
    }
}

/// The autopilot's limits and gains (a total-energy and L1-style autopilot, as in ArduPlane).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotConfig {
    /// Default cruise airspeed, m/s. 20: close to the paper's FSI case (section 4.2: Ma 0.059 at
    /// 320 K, 21 m/s) and 2 V_stall of the deployed wing.
    #[serde(deserialize_with = "positive")]
    pub cruise_airspeed_m_s: f64,
    /// Rate at which path-following changes its load-factor command, g/s. 3.
    #[serde(deserialize_with = "positive")]
    pub load_factor_rate_g_s: f64,
    /// Roll rate limit, deg/s. 60 (ArduPlane's default roll rate limits are of this order).
    #[serde(deserialize_with = "positive")]
    pub roll_rate_deg_s: f64,
    /// Bank limit in navigation, deg. 35 (ArduPlane ROLL_LIMIT_DEG default 45; kept lower here
    /// so that navigation never loads the wing beyond 1.22 g).
    #[serde(deserialize_with = "positive")]
    pub bank_limit_deg: f64,
    /// Load-factor limits of path following (not of the manoeuvre steps), g.
    pub nav_n_max: f64,
    /// Lower load-factor limit of path following, g.
    pub nav_n_min: f64,
    /// Flight-path-angle loop gain, 1/s.
    #[serde(deserialize_with = "positive")]
    pub flight_path_gain_1_s: f64,
    /// Altitude loop gain (climb-rate command per metre of error), 1/s.
    #[serde(deserialize_with = "positive")]
    pub altitude_gain_1_s: f64,
    /// Largest commanded climb rate, m/s.
    #[serde(deserialize_with = "positive")]
    pub climb_rate_max_m_s: f64,
    /// Largest commanded sink rate, m/s.
    #[serde(deserialize_with = "positive")]
    pub sink_rate_max_m_s: f64,
    /// Airspeed loop gain (acceleration command per m/s of error), 1/s.
    #[serde(deserialize_with = "positive")]
    pub airspeed_gain_1_s: f64,
    /// Largest commanded along-path acceleration, m/s^2.
    #[serde(deserialize_with = "positive")]
    pub accel_max_m_s2: f64,
    /// Heading loop gain (turn-rate command per rad of error), 1/s.
    #[serde(deserialize_with = "positive")]
    pub heading_gain_1_s: f64,
    /// L1 navigation distance, m (ArduPlane NAVL1_PERIOD 17 s x damping 0.75 / pi x V gives
    /// 60-80 m at these speeds).
    #[serde(deserialize_with = "positive")]
    pub l1_distance_m: f64,
    /// Largest flight-path angle of a `climb` step that gives none, deg. 10: what the stowed
    /// wing sustains at 16 m/s with full throttle (about 11 deg).
    #[serde(deserialize_with = "positive")]
    pub default_climb_angle_deg: f64,
    /// Flight-path gain of the flare as a multiple of `flight_path_gain_1_s`. 3: the flare
    /// (about 2 s from 3 m) is faster than the cruise loop's 0.7 s time constant allows.
    #[serde(deserialize_with = "positive")]
    pub flare_gain_factor: f64,
    /// Nose-lowering rate after touchdown, deg/s. 5.
    #[serde(deserialize_with = "positive")]
    pub derotation_rate_deg_s: f64,
    /// How much faster than the final approach speed the approach to the final is flown, m/s. 2.
    #[serde(deserialize_with = "non_negative")]
    pub approach_speed_margin_m_s: f64,
    /// Distance at which the approach fix counts as reached, m. 30 (half the L1 distance).
    #[serde(deserialize_with = "positive")]
    pub fix_capture_m: f64,
    /// Ground speed below which the roll-out has stopped, m/s. 0.2.
    #[serde(deserialize_with = "positive")]
    pub stop_speed_m_s: f64,
    /// Time the wheels must stay off the ground before the take-off counts as a lift-off, s.
    /// 0.05 (20 steps: a bounce on the gear spring is not a lift-off).
    #[serde(deserialize_with = "positive")]
    pub liftoff_confirm_s: f64,
    /// Flight-path angle within which a recovery counts as level, deg. 3 for the release
    /// recovery, which then holds level flight `release_settle_s`.
    #[serde(deserialize_with = "positive")]
    pub release_capture_deg: f64,
    /// Level flight held after the release recovery before the next step, s. 1.5.
    #[serde(deserialize_with = "non_negative")]
    pub release_settle_s: f64,
    /// Flight-path angle within which a `level_off` counts as level, deg. 2.
    #[serde(deserialize_with = "positive")]
    pub level_capture_deg: f64,
}

impl Default for AutopilotConfig {
    fn default() -> Self {
        Self {
            cruise_airspeed_m_s: 20.0,
            load_factor_rate_g_s: 3.0,
            roll_rate_deg_s: 60.0,
            bank_limit_deg: 35.0,
            nav_n_max: 1.8,
            nav_n_min: 0.3,
            flight_path_gain_1_s: 1.5,
            altitude_gain_1_s: 0.3,
            climb_rate_max_m_s: 4.0,
            sink_rate_max_m_s: 4.0,
            airspeed_gain_1_s: 0.5,
            accel_max_m_s2: 1.5,
            heading_gain_1_s: 0.6,
            l1_distance_m: 60.0,
            default_climb_angle_deg: 10.0,
            flare_gain_factor: 3.0,
            derotation_rate_deg_s: 5.0,
            approach_speed_margin_m_s: 2.0,
            fix_capture_m: 30.0,
            stop_speed_m_s: 0.2,
            liftoff_confirm_s: 0.05,
            release_capture_deg: 3.0,
            release_settle_s: 1.5,
            level_capture_deg: 2.0,
        }
    }
}

/// The integration.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationConfig {
    /// Fixed time step, s. 0.0025 s (400 Hz, ArduCopter's main-loop rate; fine enough for the
    /// 15 rad/s landing gear with RK4 and for 50 Hz IMU streams without aliasing).
    #[serde(deserialize_with = "positive")]
    pub dt_s: f64,
    /// Longest flight before the simulation gives up, s (guards against a profile that never
    /// ends, e.g. a landing that cannot be reached).
    #[serde(deserialize_with = "positive")]
    pub max_flight_time_s: f64,
}

impl Default for SimulationConfig {
    fn default() -> Self {
        Self {
            dt_s: 0.0025,
            max_flight_time_s: 900.0,
        }
    }
}

/// One step of the flight.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Step {
    /// Sit on the ground, brakes on.
    Idle(IdleStep),
    /// Arm the motor (HEARTBEAT shows armed from here).
    Arm,
    /// Disarm the motor.
    Disarm,
    /// Ground run, rotation, lift-off and initial climb.
    Takeoff(TakeoffStep),
    /// Climb (or descend) to an altitude.
    Climb(ClimbStep),
    /// Fly straight and level.
    Cruise(CruiseStep),
    /// Push over into the ~0 g window and release the wing tips (dragrope), then recover.
    Release(ReleaseStep),
    /// The elliptical route at a constant bank (paper section 5: 30 deg roll).
    Route(RouteStep),
    /// A pull-up to a positive load factor (paper section 5: +2.5 g).
    PullUp(ManoeuvreStep),
    /// A push-over to a negative load factor (paper section 5: -1 g).
    PushOver(ManoeuvreStep),
    /// Recover to level flight after a manoeuvre.
    LevelOff(LevelOffStep),
    /// Approach, flare, touchdown, roll-out to a stop.
    Land(LandStep),
}

impl Step {
    /// The step's type name as written in the profile.
    pub fn kind(&self) -> &'static str {
        match self {
            Step::Idle(_) => "idle",
            Step::Arm => "arm",
            Step::Disarm => "disarm",
            Step::Takeoff(_) => "takeoff",
            Step::Climb(_) => "climb",
            Step::Cruise(_) => "cruise",
            Step::Release(_) => "release",
            Step::Route(_) => "route",
            Step::PullUp(_) => "pull_up",
            Step::PushOver(_) => "push_over",
            Step::LevelOff(_) => "level_off",
            Step::Land(_) => "land",
        }
    }
}

/// `idle`: on the ground.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdleStep {
    /// How long, s.
    #[serde(deserialize_with = "non_negative")]
    pub duration_s: f64,
}

/// `takeoff`: full-throttle ground run along the runway, rotation, lift-off, initial climb.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TakeoffStep {
    /// Runway heading, deg (compass: 0 north, 90 east).
    pub heading_deg: f64,
    /// Airspeed at which the rotation starts, m/s. 14: 1.1 V_stall of the stowed wing (12.8 m/s).
    #[serde(deserialize_with = "positive")]
    pub rotate_airspeed_m_s: f64,
    /// Pitch attitude of the rotation, deg. 10.
    pub rotate_pitch_deg: f64,
    /// Pitch rate of the rotation, deg/s. 8.
    #[serde(deserialize_with = "positive")]
    pub pitch_rate_deg_s: f64,
    /// Largest flight-path angle of the initial climb, deg. 10.
    pub climb_angle_deg: f64,
    /// Initial-climb airspeed, m/s. 16.
    #[serde(deserialize_with = "positive")]
    pub climb_airspeed_m_s: f64,
    /// The step ends at this height above the runway, m. 10.
    #[serde(deserialize_with = "positive")]
    pub until_height_m: f64,
}

impl Default for TakeoffStep {
    fn default() -> Self {
        Self {
            heading_deg: 90.0,
            rotate_airspeed_m_s: 14.0,
            rotate_pitch_deg: 10.0,
            pitch_rate_deg_s: 8.0,
            climb_angle_deg: 10.0,
            climb_airspeed_m_s: 16.0,
            until_height_m: 10.0,
        }
    }
}

/// `climb`: climb (or descend) to `altitude_m` at `airspeed_m_s`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClimbStep {
    /// Target height above home, m.
    pub altitude_m: f64,
    /// Airspeed, m/s (default: the autopilot's cruise airspeed).
    #[serde(default, deserialize_with = "opt_positive")]
    pub airspeed_m_s: Option<f64>,
    /// Largest flight-path angle, deg (default 10).
    #[serde(default, deserialize_with = "opt_positive")]
    pub max_climb_angle_deg: Option<f64>,
    /// Track to hold, deg compass (default: the track at the start of the step).
    #[serde(default)]
    pub heading_deg: Option<f64>,
}

/// `cruise`: straight and level for a time or a distance.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CruiseStep {
    /// Airspeed, m/s (default: the autopilot's cruise airspeed).
    #[serde(default, deserialize_with = "opt_positive")]
    pub airspeed_m_s: Option<f64>,
    /// Height above home, m (default: the height at the start of the step).
    #[serde(default)]
    pub altitude_m: Option<f64>,
    /// Track, deg compass (default: the track at the start of the step).
    #[serde(default)]
    pub heading_deg: Option<f64>,
    /// Duration, s (give this or `distance_m`).
    #[serde(default, deserialize_with = "opt_positive")]
    pub duration_s: Option<f64>,
    /// Ground distance, m (give this or `duration_s`).
    #[serde(default, deserialize_with = "opt_positive")]
    pub distance_m: Option<f64>,
}

/// What triggers the wing release in a `release` step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReleaseTrigger {
    /// The vehicle releases by itself inside the ~0 g window (no operator needed).
    #[default]
    Auto,
    /// The vehicle loiters until a release command (MAV_CMD_DO_GRIPPER) arrives, then flies the
    /// ~0 g push-over and releases inside it.
    Command,
}

/// `release`: an unloaded (~0 g) push-over in which the dragrope is released so that the wing
/// tips deploy without aerodynamic load, then a recovery to level flight.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReleaseStep {
    /// What triggers the release.
    pub trigger: ReleaseTrigger,
    /// Entry airspeed, m/s. 20.
    #[serde(deserialize_with = "positive")]
    pub airspeed_m_s: f64,
    /// Flight-path angle to pull up to before pushing over, deg. 20: the ballistic arc then
    /// crosses the horizontal in the middle of the window and ends about 25 deg nose-down.
    pub entry_climb_angle_deg: f64,
    /// Load-factor limit while pulling up to the entry angle, g. 1.6.
    pub entry_n_max: f64,
    /// Load factor held in the window, g. 0.0 (ballistic).
    pub n_z: f64,
    /// Onset rate into and out of the window, g/s. 3.
    #[serde(deserialize_with = "positive")]
    pub onset_rate_g_s: f64,
    /// Time the window's load factor is held, s. 1.8: |n_z| < 0.2 g for about 1.9 s.
    #[serde(deserialize_with = "positive")]
    pub hold_s: f64,
    /// Release instant after the hold starts, s. 0.5: 0.57 s of unloaded flight before the
    /// release, 1.3 s after it for the ~0.5 s deployment.
    #[serde(deserialize_with = "non_negative")]
    pub release_after_s: f64,
    /// Load-factor limit of the recovery to level flight, g. 2.0 (stays below the +2.5 g test).
    pub recover_n_max: f64,
    /// With `trigger: command`, how long to wait for the command before going on stowed, s.
    #[serde(deserialize_with = "positive")]
    pub command_timeout_s: f64,
    /// With `trigger: command`, the bank of the holding orbit while waiting, deg. 20.
    pub wait_bank_deg: f64,
}

impl Default for ReleaseStep {
    fn default() -> Self {
        Self {
            trigger: ReleaseTrigger::Auto,
            airspeed_m_s: 20.0,
            entry_climb_angle_deg: 20.0,
            entry_n_max: 1.6,
            n_z: 0.0,
            onset_rate_g_s: 3.0,
            hold_s: 1.8,
            release_after_s: 0.5,
            recover_n_max: 2.0,
            command_timeout_s: 120.0,
            wait_bank_deg: 20.0,
        }
    }
}

/// Direction of the route's turns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TurnDirection {
    /// Counter-clockwise seen from above.
    #[default]
    Left,
    /// Clockwise seen from above.
    Right,
}

/// `route`: the elliptical route of paper section 5, flown as a racetrack (two straights and two
/// 180 deg turns at a constant bank), the closest constant-bank route to an ellipse.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RouteStep {
    /// Bank angle in the turns, deg. Paper section 5: 30 deg roll.
    pub bank_deg: f64,
    /// Airspeed, m/s (default: the autopilot's cruise airspeed; the paper flies it "under the
    /// cruise throttle state").
    #[serde(deserialize_with = "opt_positive")]
    pub airspeed_m_s: Option<f64>,
    /// Height above home, m (default: the height at the start of the step).
    pub altitude_m: Option<f64>,
    /// Length of each straight, m. 60.
    #[serde(deserialize_with = "non_negative")]
    pub straight_m: f64,
    /// Laps, each two straights and two 180 deg turns; a half lap ends after one turn, heading
    /// back the way the route started (twice the laps must be a whole number). 1.
    #[serde(deserialize_with = "positive")]
    pub laps: f64,
    /// Turn direction.
    pub turn: TurnDirection,
}

impl Default for RouteStep {
    fn default() -> Self {
        Self {
            bank_deg: 30.0, // paper section 5
            airspeed_m_s: None,
            altitude_m: None,
            straight_m: 60.0,
            laps: 1.0,
            turn: TurnDirection::Left,
        }
    }
}

/// `pull_up` / `push_over`: ramp the body-normal load factor to `n_z` and hold it.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManoeuvreStep {
    /// Load factor to reach and hold, g (body-normal, as the accelerometer measures it:
    /// n_z = -a_z,FRD / g).
    pub n_z: f64,
    /// Onset rate, g/s. Default 3.
    #[serde(default = "default_onset", deserialize_with = "positive")]
    pub onset_rate_g_s: f64,
    /// Time the load factor is held once reached, s. Default 1.0.
    #[serde(default = "default_hold", deserialize_with = "positive")]
    pub hold_s: f64,
    /// Accelerate in level flight to this airspeed before the manoeuvre, m/s (default: none).
    #[serde(default, deserialize_with = "opt_positive")]
    pub entry_airspeed_m_s: Option<f64>,
    /// Throttle during the manoeuvre, 0..1. Default 1.0.
    #[serde(default = "default_throttle", deserialize_with = "fraction")]
    pub throttle: f64,
}

fn default_onset() -> f64 {
    3.0
}
fn default_hold() -> f64 {
    1.0
}
fn default_throttle() -> f64 {
    1.0
}

/// `level_off`: back to level flight with bounded load factor, then hold it.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LevelOffStep {
    /// Height to level off at, m above home (default: wherever the flight path is level again).
    pub altitude_m: Option<f64>,
    /// Airspeed, m/s (default: the autopilot's cruise airspeed).
    #[serde(deserialize_with = "opt_positive")]
    pub airspeed_m_s: Option<f64>,
    /// Upper load-factor limit of the recovery, g. 2.0.
    pub n_max: f64,
    /// Lower load-factor limit of the recovery, g. 0.0.
    pub n_min: f64,
    /// Level flight to hold after the recovery before the step ends, s. 2.
    #[serde(deserialize_with = "non_negative")]
    pub settle_s: f64,
}

impl Default for LevelOffStep {
    fn default() -> Self {
        Self {
            altitude_m: None,
            airspeed_m_s: None,
            n_max: 2.0,
            n_min: 0.0,
            settle_s: 2.0,
        }
    }
}

/// `land`: approach on an L1 track and a glide path, flare, touchdown and roll-out to a stop.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LandStep {
    /// Landing direction, deg compass. Default 270 (the reciprocal of the default take-off).
    pub heading_deg: f64,
    /// Touchdown point, m east of home.
    pub touchdown_east_m: f64,
    /// Touchdown point, m north of home.
    pub touchdown_north_m: f64,
    /// Height of the approach before the glide path, m. 30.
    #[serde(deserialize_with = "positive")]
    pub approach_altitude_m: f64,
    /// Glide-path angle, deg. 7 (UAV approaches are steeper than the 3 deg ILS path).
    #[serde(deserialize_with = "positive")]
    pub glide_slope_deg: f64,
    /// Approach airspeed, m/s. 15 (1.5 V_stall of the deployed wing).
    #[serde(deserialize_with = "positive")]
    pub approach_airspeed_m_s: f64,
    /// Length of the straight final before the glide path starts, m. 80.
    #[serde(deserialize_with = "non_negative")]
    pub intercept_m: f64,
    /// Flare height, m. 3.
    #[serde(deserialize_with = "positive")]
    pub flare_height_m: f64,
    /// Sink rate the flare ends with at touchdown, m/s. 0.25.
    #[serde(deserialize_with = "positive")]
    pub flare_sink_rate_m_s: f64,
    /// Time from stopping to disarming, s. 2.
    #[serde(deserialize_with = "non_negative")]
    pub disarm_after_s: f64,
    /// Zero-lift drag coefficient the landing configuration adds on the final, in the flare and
    /// on the roll-out (flaperons drooped / crow, as glider-like UAVs land). 0.03: it brings the
    /// idle glide of the deployed wing from about 4.5 deg to 7.5 deg, so that a 6 deg glide path
    /// can be held (the clean wing is too efficient to descend steeper than its glide angle).
    #[serde(deserialize_with = "non_negative")]
    pub landing_drag_cd0: f64,
}

impl Default for LandStep {
    fn default() -> Self {
        Self {
            heading_deg: 270.0,
            touchdown_east_m: 0.0,
            touchdown_north_m: 0.0,
            approach_altitude_m: 30.0,
            glide_slope_deg: 7.0,
            approach_airspeed_m_s: 15.0,
            intercept_m: 80.0,
            flare_height_m: 3.0,
            flare_sink_rate_m_s: 0.25,
            disarm_after_s: 2.0,
            landing_drag_cd0: 0.03,
        }
    }
}

/// A number check run inside the YAML scalar's own deserialization, so that serde_yaml reports
/// the error at the scalar's line and column with the field path.
struct Checked {
    check: fn(f64) -> Result<f64, String>,
}

impl<'de> serde::de::Visitor<'de> for Checked {
    type Value = f64;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a number")
    }

    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<f64, E> {
        (self.check)(v).map_err(E::custom)
    }

    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<f64, E> {
        self.visit_f64(v as f64)
    }

    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<f64, E> {
        self.visit_f64(v as f64)
    }
}

struct CheckedOption {
    check: fn(f64) -> Result<f64, String>,
}

impl<'de> serde::de::Visitor<'de> for CheckedOption {
    type Value = Option<f64>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a number or nothing")
    }

    fn visit_none<E: serde::de::Error>(self) -> Result<Option<f64>, E> {
        Ok(None)
    }

    fn visit_unit<E: serde::de::Error>(self) -> Result<Option<f64>, E> {
        Ok(None)
    }

    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Option<f64>, D::Error> {
        d.deserialize_f64(Checked { check: self.check }).map(Some)
    }
}

fn check_positive(v: f64) -> Result<f64, String> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be > 0, got {v}"))
    }
}

fn check_non_negative(v: f64) -> Result<f64, String> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("must be >= 0, got {v}"))
    }
}

fn check_fraction(v: f64) -> Result<f64, String> {
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("must be between 0 and 1, got {v}"))
    }
}

fn positive<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    d.deserialize_f64(Checked {
        check: check_positive,
    })
}

fn non_negative<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    d.deserialize_f64(Checked {
        check: check_non_negative,
    })
}

fn fraction<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    d.deserialize_f64(Checked {
        check: check_fraction,
    })
}

fn opt_positive<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    d.deserialize_option(CheckedOption {
        check: check_positive,
    })
}

impl Profile {
    /// Parses and validates a profile from YAML text; `file` names it in errors.
    pub fn from_yaml_str(text: &str, file: &str) -> Result<Profile, ProfileError> {
        let profile: Profile = serde_yaml::from_str(text).map_err(|e| {
            let (line, column) = e
                .location()
                .map(|l| (l.line(), l.column()))
                .unwrap_or((0, 0));
            ProfileError::Parse {
                file: file.to_string(),
                line,
                column,
                message: e.to_string(),
            }
        })?;
        let lines = StepLines::scan(text);
        profile.validate().map_err(|v| ProfileError::Invalid {
            file: file.to_string(),
            line: match v.step {
                Some(i) => lines.step_line(i),
                None => lines.section_line(v.field.split('.').next().unwrap_or("")),
            },
            field: v.field,
            message: v.message,
        })?;
        Ok(profile)
    }

    /// Reads, parses and validates a profile file.
    pub fn load(path: &Path) -> Result<Profile, ProfileError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ProfileError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_yaml_str(&text, &file)
    }

    /// A shipped profile by name: `default`, `exceedance`, `gusts`, `commanded` or `short` (None for
    /// other names).
    pub fn builtin(name: &str) -> Option<Result<Profile, ProfileError>> {
        let (text, file) = match name {
            "default" => (DEFAULT_PROFILE_YAML, "profiles/default.yaml"),
            "exceedance" => (EXCEEDANCE_PROFILE_YAML, "profiles/exceedance.yaml"),
            "gusts" => (GUSTS_PROFILE_YAML, "profiles/gusts.yaml"),
            "commanded" => (COMMANDED_PROFILE_YAML, "profiles/commanded.yaml"),
            "short" => (SHORT_PROFILE_YAML, "profiles/short.yaml"),
            _ => return None,
        };
        Some(Self::from_yaml_str(text, file))
    }

    /// A shipped profile if `name_or_path` names one (`default`, `exceedance`, `gusts`,
    /// `commanded`, `short`),
    /// otherwise the profile file at that path.
    pub fn named(name_or_path: &str) -> Result<Profile, ProfileError> {
        match Self::builtin(name_or_path) {
            Some(p) => p,
            None => Self::load(Path::new(name_or_path)),
        }
    }

    /// The default profile (the whole flight test of paper section 5).
    pub fn default_flight_test() -> Result<Profile, ProfileError> {
        Self::from_yaml_str(DEFAULT_PROFILE_YAML, "profiles/default.yaml")
    }

    /// Checks across fields and against the aircraft. Single-field ranges are checked while
    /// parsing (so that their errors carry the exact line and column).
    fn validate(&self) -> Result<(), Violation> {
        let a = &self.aircraft;
        let w = &self.wing;
        let sec = |field: &str, message: String| Violation {
            step: None,
            field: field.to_string(),
            message,
        };
        if !(a.cl_max > 0.0 && a.cl_max.is_finite()) {
            return Err(sec(
                "aircraft.cl_max",
                format!("must be > 0, got {}", a.cl_max),
            ));
        }
        if !(a.cl_min < 0.0 && a.cl_min.is_finite()) {
            return Err(sec(
                "aircraft.cl_min",
                format!("must be < 0, got {}", a.cl_min),
            ));
        }
        if w.expanded_rib_spacing_m <= w.folded_rib_spacing_m {
            return Err(sec(
                "wing.expanded_rib_spacing_m",
                format!(
                    "must exceed folded_rib_spacing_m ({} m), got {} m",
                    w.folded_rib_spacing_m, w.expanded_rib_spacing_m
                ),
            ));
        }
        let geo = crate::aircraft::WingGeometry::new(a, w);
        if geo.stowed_span_m <= 0.2 * a.span_m {
            return Err(sec(
                "wing.units_per_side",
                format!(
                    "{} units of {} m extension each leave a stowed span of {:.3} m of the {} m \
                     span: too short (the fixed inner wing must keep at least 20 %)",
                    w.units_per_side,
                    w.expanded_rib_spacing_m - w.folded_rib_spacing_m,
                    geo.stowed_span_m,
                    a.span_m
                ),
            ));
        }
        let b = &self.battery;
        if b.cells == 0 {
            return Err(sec("battery.cells", "must be >= 1".into()));
        }
        if b.empty_cell_voltage_v >= b.full_cell_voltage_v {
            return Err(sec(
                "battery.empty_cell_voltage_v",
                "must be below full_cell_voltage_v".into(),
            ));
        }
        let ap = &self.autopilot;
        if !(ap.nav_n_min < 1.0 && ap.nav_n_max > 1.0) {
            return Err(sec(
                "autopilot.nav_n_max",
                format!(
                    "path-following limits must bracket 1 g, got nav_n_min {} and nav_n_max {}",
                    ap.nav_n_min, ap.nav_n_max
                ),
            ));
        }
        if ap.bank_limit_deg >= 80.0 {
            return Err(sec("autopilot.bank_limit_deg", "must be < 80 deg".into()));
        }
        if self.simulation.dt_s > 0.02 {
            return Err(sec(
                "simulation.dt_s",
                format!(
                    "must be <= 0.02 s (the landing gear and 50 Hz streams need it), got {}",
                    self.simulation.dt_s
                ),
            ));
        }
        if self.steps.is_empty() {
            return Err(sec("steps", "the profile has no steps".into()));
        }
        let weight = a.mass_kg * crate::atmosphere::G0;
        let rho0 = crate::atmosphere::isa(self.environment.home_alt_amsl_m, 0.0).density;
        let mut airborne = false;
        let mut armed = false;
        for (i, step) in self.steps.iter().enumerate() {
            let err = |field: &str, message: String| Violation {
                step: Some(i),
                field: format!(
                    "steps[{i}].{}{}{field}",
                    step.kind(),
                    if field.is_empty() { "" } else { "." }
                ),
                message,
            };
            let needs_air = !matches!(
                step,
                Step::Idle(_) | Step::Arm | Step::Disarm | Step::Takeoff(_)
            );
            if needs_air && !airborne {
                return Err(err(
                    "",
                    "this step is flown in the air, but no takeoff step comes before it".into(),
                ));
            }
            match step {
                Step::Idle(_) | Step::Disarm => {
                    if airborne {
                        return Err(err(
                            "",
                            "cannot be flown in the air (comes after takeoff and before land)"
                                .into(),
                        ));
                    }
                    if matches!(step, Step::Disarm) {
                        armed = false;
                    }
                }
                Step::Arm => armed = true,
                Step::Takeoff(s) => {
                    if airborne {
                        return Err(err("", "the vehicle is already in the air".into()));
                    }
                    if !armed {
                        return Err(err(
                            "",
                            "the motor is not armed: put an `arm` step before the takeoff".into(),
                        ));
                    }
                    if !(0.0..=360.0).contains(&s.heading_deg) {
                        return Err(err(
                            "heading_deg",
                            format!("must be in 0..360, got {}", s.heading_deg),
                        ));
                    }
                    if !(0.0..=25.0).contains(&s.rotate_pitch_deg) {
                        return Err(err(
                            "rotate_pitch_deg",
                            format!("must be in 0..25 deg, got {}", s.rotate_pitch_deg),
                        ));
                    }
                    if !(1.0..=30.0).contains(&s.climb_angle_deg) {
                        return Err(err(
                            "climb_angle_deg",
                            format!("must be in 1..30 deg, got {}", s.climb_angle_deg),
                        ));
                    }
                    airborne = true;
                }
                Step::Climb(s) => {
                    if s.altitude_m < 5.0 {
                        return Err(err(
                            "altitude_m",
                            format!("must be >= 5 m above home, got {}", s.altitude_m),
                        ));
                    }
                    if let Some(g) = s.max_climb_angle_deg
                        && g > 30.0
                    {
                        return Err(err(
                            "max_climb_angle_deg",
                            format!("must be <= 30 deg, got {g}"),
                        ));
                    }
                }
                Step::Cruise(s) => {
                    if s.duration_s.is_none() == s.distance_m.is_none() {
                        return Err(err(
                            "duration_s",
                            "give exactly one of duration_s and distance_m".into(),
                        ));
                    }
                    if let Some(h) = s.altitude_m
                        && h < 5.0
                    {
                        return Err(err(
                            "altitude_m",
                            format!("must be >= 5 m above home, got {h}"),
                        ));
                    }
                }
                Step::Release(s) => {
                    if s.release_after_s >= s.hold_s {
                        return Err(err(
                            "release_after_s",
                            format!(
                                "the release ({} s into the hold) must fall inside the hold ({} s)",
                                s.release_after_s, s.hold_s
                            ),
                        ));
                    }
                    if s.n_z.abs() > 0.5 {
                        return Err(err(
                            "n_z",
                            format!(
                                "the release window must be near 0 g (|n_z| <= 0.5), got {}",
                                s.n_z
                            ),
                        ));
                    }
                    if !(0.0..=40.0).contains(&s.entry_climb_angle_deg) {
                        return Err(err(
                            "entry_climb_angle_deg",
                            format!("must be in 0..40 deg, got {}", s.entry_climb_angle_deg),
                        ));
                    }
                    if !(s.entry_n_max > 1.0 && s.entry_n_max <= 2.5) {
                        return Err(err(
                            "entry_n_max",
                            format!("must be in (1, 2.5] g, got {}", s.entry_n_max),
                        ));
                    }
                    if !(s.recover_n_max > 1.0 && s.recover_n_max <= 3.0) {
                        return Err(err(
                            "recover_n_max",
                            format!("must be in (1, 3] g, got {}", s.recover_n_max),
                        ));
                    }
                    if !(0.0..=45.0).contains(&s.wait_bank_deg) {
                        return Err(err(
                            "wait_bank_deg",
                            format!("must be in 0..45 deg, got {}", s.wait_bank_deg),
                        ));
                    }
                }
                Step::Route(s) => {
                    if !(5.0..=60.0).contains(&s.bank_deg) {
                        return Err(err(
                            "bank_deg",
                            format!("must be in 5..60 deg, got {}", s.bank_deg),
                        ));
                    }
                    if (2.0 * s.laps).fract() != 0.0 {
                        return Err(err(
                            "laps",
                            format!(
                                "must be a whole number of half laps (0.5, 1, 1.5, ...), got {}",
                                s.laps
                            ),
                        ));
                    }
                    if let Some(h) = s.altitude_m
                        && h < 5.0
                    {
                        return Err(err(
                            "altitude_m",
                            format!("must be >= 5 m above home, got {h}"),
                        ));
                    }
                }
                Step::PullUp(s) | Step::PushOver(s) => {
                    let pull = matches!(step, Step::PullUp(_));
                    if pull && s.n_z <= 1.0 {
                        return Err(err(
                            "n_z",
                            format!("a pull-up must exceed 1 g, got {}", s.n_z),
                        ));
                    }
                    if !pull && s.n_z >= 1.0 {
                        return Err(err(
                            "n_z",
                            format!("a push-over must be below 1 g, got {}", s.n_z),
                        ));
                    }
                    if !(-3.0..=6.0).contains(&s.n_z) {
                        return Err(err("n_z", format!("must be in -3..6 g, got {}", s.n_z)));
                    }
                    // The load factor must be reachable within the lift limits at the entry speed
                    // (paper section 5's +2.5 g / -1 g; V-n stall lines n = +-(V / V_S)^2).
                    if let Some(v) = s.entry_airspeed_m_s {
                        let q_s = 0.5 * rho0 * v * v * a.area_m2;
                        let cl = s.n_z * weight / q_s;
                        if cl > a.cl_max || cl < a.cl_min {
                            return Err(err(
                                "n_z",
                                format!(
                                    "{} g needs a lift coefficient of {:.2} at entry_airspeed_m_s {} \
                                     (limits {} .. {}): fly faster or ask for less",
                                    s.n_z, cl, v, a.cl_min, a.cl_max
                                ),
                            ));
                        }
                    }
                }
                Step::LevelOff(s) => {
                    if !(s.n_max > 1.0 && s.n_min < 1.0) {
                        return Err(err(
                            "n_max",
                            format!(
                                "the limits must bracket 1 g, got n_min {} and n_max {}",
                                s.n_min, s.n_max
                            ),
                        ));
                    }
                }
                Step::Land(s) => {
                    if !(0.0..=360.0).contains(&s.heading_deg) {
                        return Err(err(
                            "heading_deg",
                            format!("must be in 0..360, got {}", s.heading_deg),
                        ));
                    }
                    if s.glide_slope_deg > 15.0 {
                        return Err(err(
                            "glide_slope_deg",
                            format!("must be <= 15 deg, got {}", s.glide_slope_deg),
                        ));
                    }
                    if s.flare_height_m >= s.approach_altitude_m {
                        return Err(err(
                            "flare_height_m",
                            "must be below approach_altitude_m".into(),
                        ));
                    }
                    airborne = false;
                }
            }
        }
        if airborne {
            return Err(Violation {
                step: Some(self.steps.len() - 1),
                field: "steps".into(),
                message: "the profile takes off but never lands: end it with a `land` step".into(),
            });
        }
        Ok(())
    }
}

/// A validation failure before it gets its file and line.
struct Violation {
    step: Option<usize>,
    field: String,
    message: String,
}

/// Lines of the items of the top-level `steps:` list and of the top-level sections, found by a
/// scan of block-style YAML (flow-style lists give no lines: 0).
struct StepLines {
    steps: Vec<usize>,
    sections: Vec<(String, usize)>,
}

impl StepLines {
    fn scan(text: &str) -> Self {
        let mut steps = Vec::new();
        let mut sections = Vec::new();
        let mut in_steps = false;
        let mut item_indent: Option<usize> = None;
        for (n, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("");
            if line.trim().is_empty() {
                continue;
            }
            let indent = line.len() - line.trim_start().len();
            if indent == 0 {
                let key = line.split(':').next().unwrap_or("").trim().to_string();
                in_steps = key == "steps";
                item_indent = None;
                sections.push((key, n + 1));
                continue;
            }
            if in_steps && line.trim_start().starts_with('-') {
                let ind = *item_indent.get_or_insert(indent);
                if indent == ind {
                    steps.push(n + 1);
                }
            }
        }
        Self { steps, sections }
    }

    fn step_line(&self, i: usize) -> usize {
        self.steps.get(i).copied().unwrap_or(0)
    }

    fn section_line(&self, name: &str) -> usize {
        self.sections
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, l)| *l)
            .unwrap_or(0)
    }
}

//! Flight model and flight-test profile of the simulated UAV (paper section 5, Table 1): no ROS,
//! no MAVLink.
//!
//! The aircraft is the paper's prototype (Table 1: 3.01 kg, 2.00 m span, 0.40 m^2, 0.20 m chord)
//! with its spanwise morphing wing tips (section 2.1: five units per tip, 66 mm folded to 144 mm
//! expanded rib spacing) stowed until the dragrope release. It flies a [`Profile`] (YAML):
//! ground run, take-off, climb, the release in a ~0 g push-over, the elliptical route at 30 deg
//! roll, a pull-up to +2.5 g and a push-over to -1 g (section 5), approach and landing.
//!
//! Units are SI (m, s, rad, kg, N, Pa, J) except where a name says otherwise (profile fields
//! carry their unit in their name; load factors are in g). Frames: world ENU with its origin at
//! home on the runway, body FLU (REP-103); [`Sample`] also gives the NED/FRD quantities MAVLink
//! uses, named so.
//!
//! ```
//! use morphwing_flight::{fly_profile, Profile};
//! let profile = Profile::default_flight_test().expect("the shipped profile is valid");
//! let record = fly_profile(&profile, 1, 8); // every 8th step: 50 Hz
//! let peak = record.samples.iter().map(|s| s.n_z).fold(f64::MIN, f64::max);
//! assert!((peak - 2.5).abs() < 0.05);
//! ```

pub mod aircraft;
pub mod atmosphere;
pub mod frames;
pub mod noise;
pub mod profile;
pub mod sample;
pub mod sim;
pub mod wind;

pub use aircraft::{AeroModel, WingGeometry};
pub use frames::Geodetic;
pub use profile::{Profile, ProfileError, ReleaseTrigger, Step};
pub use sample::{FlightRecord, fly_profile};
pub use sim::{Event, EventKind, Phase, ReleaseResponse, Sample, SimError, Simulator};

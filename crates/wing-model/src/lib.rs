//! Deployment dynamics of the spanwise morphing wing (paper sections 2.1, 2.3, 3): no ROS.
//!
//! The morphing segment of the wing is a chain of Sarrus-linkage units that spring open after
//! release and snap-lock (Wu et al., Aerosp. Sci. Technol. 2024, doi:10.1016/j.ast.2024.109586).
//! This crate simulates that deployment with three models ([`Model`]):
//!
//! * `paper-chain` — the paper's n-unit spring-slider chain, eq. (27)-(33), k/m from the paper's
//!   single-unit time; with `lock: false` it reproduces the paper's free-system times;
//! * `nonlinear` — the paper's single-unit model, eq. (16)-(26) (sign of eq. (26) corrected);
//! * `coupled` — n nonlinear units in series, each carried on the moving rib of the unit inboard
//!   of it: the model to use for design (lock energies, deployment time).
//!
//! Derivations, the comparison with every printed number of the paper and the evidence where the
//! paper is wrong are in [`docs`].
//!
//! # Use
//!
//! ```
//! use morphwing_wing::{simulate, LockState, Model, SimOptions, WingParams, WingPhase};
//!
//! let params = WingParams::default(); // or WingParams::from_yaml_file("wing.yaml")?
//! let dep = simulate(&params, Model::Coupled, 5, SimOptions { lock: true })?;
//! // index 1 is the root unit, 5 the tip; times in s after release
//! let tip = &dep.units[4];
//! assert_eq!(tip.lock_state, LockState::Locked);
//! assert!(tip.lock_time_s.unwrap() < dep.units[0].lock_time_s.unwrap());
//! // sample the dense trajectory at any time (cheap, exact at the lock instants)
//! let s = dep.sample(0.3);
//! assert_eq!(s.phase, WingPhase::Deploying);
//! assert!(s.extension_fraction > 0.0 && s.extension_fraction < 1.0);
//! let end = dep.sample(dep.fully_deployed_time_s.unwrap());
//! assert_eq!(end.phase, WingPhase::DeployedLocked);
//! assert!((end.semi_span_m - 1.0).abs() < 1e-12); // 2.00 m span, Table 1
//! # Ok::<(), morphwing_wing::WingError>(())
//! ```
//!
//! The command line (`morphwing sim deploy`) is [`cli::DeployArgs`] and [`cli::run_deploy`];
//! the outputs (JSON summary, CSV time series, SVG plot) are in [`output`].
//!
//! Units are SI (m, s, rad, kg, N, J). Spanwise distances are along the span line, outboard
//! positive; the crate has no other frame.
#![warn(missing_docs)]

pub mod cli;
pub mod docs;
pub mod error;
pub mod geometry;
mod linalg;
pub mod linear;
pub mod model;
mod ode;
pub mod output;
pub mod params;
pub mod sim;

pub use error::{Location, WingError};
pub use geometry::{SpanGeometry, UnitGeometry};
pub use model::Model;
pub use params::WingParams;
pub use sim::{
    Deployment, DeploymentEvent, EnergyBreakdown, EventKind, IntegrationStats, LockState,
    SimOptions, Snapshot, UnitResult, UnitSnapshot, WingPhase, simulate, simulate_with_progress,
};

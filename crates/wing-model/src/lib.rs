//! Deployment dynamics of the spanwise morphing wing (paper sections 2.1, 2.3, 3): no ROS.
#![warn(missing_docs)]

pub mod cli;
pub mod error;
pub mod geometry;
pub mod linear;
mod linalg;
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
    simulate, simulate_with_progress, Deployment, DeploymentEvent, EnergyBreakdown, EventKind,
    IntegrationStats, LockState, SimOptions, Snapshot, UnitResult, UnitSnapshot, WingPhase,
};

//! The simulated flight-test UAV.

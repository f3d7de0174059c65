//! Flight model and flight-test profile of the simulated UAV (paper section 5, Table 1): no ROS.

//! Deployment dynamics of the spanwise morphing wing (paper sections 2.1, 2.3, 3): no ROS.

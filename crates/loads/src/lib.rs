//! Load factor against the structural limits of the morphing wing, overload events and the V-n diagram: no ROS.

//! MAVLink framing, signing, link health, transports, tlog files and the MAVROS-compatible conversion to ROS messages: no DDS.

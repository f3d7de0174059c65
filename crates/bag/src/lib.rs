//! rosbag2-compatible MCAP bags: crash-safe writer, streaming reader, recovery, inspection: no ROS.

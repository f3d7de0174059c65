#!/usr/bin/env python3
"""A small MAVLink -> ROS 2 bridge in Python (pymavlink + rclpy), the baseline of the bridge
benchmark: ATTITUDE -> sensor_msgs/Imu on `imu/data` (orientation ENU <- FLU by MAVROS's
quaternion product, angular velocity FLU, linear acceleration from the last HIGHRES_IMU in FLU,
MAVROS covariances) and HIGHRES_IMU -> `imu/data_raw`, stamped with the receive time; the same
conversion and the same QoS (reliable, keep last 10) as `morphwing node mavlink-bridge`.

    python py_bridge.py --url udpin:127.0.0.1:14550 --namespace /py
"""

from __future__ import annotations

import argparse
import math
import os
import signal

os.environ["MAVLINK20"] = "1"


def hamilton(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


def q_axis(axis, angle):
    s, c = math.sin(angle / 2), math.cos(angle / 2)
    v = [0.0, 0.0, 0.0]
    v[axis] = s
    return (c, *v)


def q_from_rpy(r, p, y):
    return hamilton(hamilton(q_axis(2, y), q_axis(1, p)), q_axis(0, r))


NED_ENU = q_from_rpy(math.pi, 0.0, math.pi / 2)
AIRCRAFT_BASELINK = q_from_rpy(math.pi, 0.0, 0.0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--namespace", default="/py")
    args = ap.parse_args()

    import rclpy
    from pymavlink import mavutil
    from sensor_msgs.msg import Imu

    rclpy.init()
    node = rclpy.create_node("py_mavlink_bridge", namespace=args.namespace)
    pub = node.create_publisher(Imu, "imu/data", 10)
    raw_pub = node.create_publisher(Imu, "imu/data_raw", 10)
    conn = mavutil.mavlink_connection(args.url, source_system=1, source_component=191, dialect="ardupilotmega")
    clock = node.get_clock()
    ori_cov = [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]
    gv = math.radians(0.02) ** 2
    gyro_cov = [gv, 0, 0, 0, gv, 0, 0, 0, gv]
    av = 0.0003 ** 2
    acc_cov = [av, 0, 0, 0, av, 0, 0, 0, av]
    unknown = [-1.0, 0, 0, 0, 0, 0, 0, 0, 0]
    accel = None
    running = [True]
    signal.signal(signal.SIGTERM, lambda *_: running.__setitem__(0, False))
    signal.signal(signal.SIGINT, lambda *_: running.__setitem__(0, False))
    while running[0]:
        m = conn.recv_match(blocking=True, timeout=0.1)
        if m is None:
            continue
        t = m.get_type()
        if t == "ATTITUDE":
            now = clock.now().to_msg()
            w, x, y, z = hamilton(hamilton(NED_ENU, q_from_rpy(m.roll, m.pitch, m.yaw)), AIRCRAFT_BASELINK)
            msg = Imu()
            msg.header.stamp = now
            msg.header.frame_id = "base_link"
            msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = x, y, z, w
            msg.orientation_covariance = ori_cov
            msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (
                m.rollspeed, -m.pitchspeed, -m.yawspeed)
            msg.angular_velocity_covariance = gyro_cov
            if accel is None:
                msg.linear_acceleration_covariance = unknown
            else:
                msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = accel
                msg.linear_acceleration_covariance = acc_cov
            pub.publish(msg)
        elif t == "HIGHRES_IMU":
            now = clock.now().to_msg()
            accel = (m.xacc, -m.yacc, -m.zacc)
            msg = Imu()
            msg.header.stamp = now
            msg.header.frame_id = "base_link"
            msg.orientation_covariance = unknown
            msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (m.xgyro, -m.ygyro, -m.zgyro)
            msg.angular_velocity_covariance = gyro_cov
            msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = accel
            msg.linear_acceleration_covariance = acc_cov
            raw_pub.publish(msg)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()

"""Conversions through the running node: pymavlink frames into `morphwing node mavlink-bridge`
over UDP, rclpy subscribers on the node's topics receive exactly the converted values.

The expected values are computed here, independently of the Rust code: orientations from
rotation matrices with scipy (R_enu<-flu = C_enu<-ned * R_ned<-frd * C_frd<-flu), and also with
MAVROS's own quaternion product (ftf_frame_conversions.cpp) for the sign; body vectors FRD ->
FLU (x, -y, -z); the unit scalings of MAVROS's imu, global_position and vfr_hud plugins."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from bridgehelp import G, Collector, Encoder, UdpVehicle, bridge, free_port, latched_qos, ros_time_ns  # noqa: F401 (fixture)
from conftest import require_env, wait_until

C_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
C_FRD_FLU = np.diag([1.0, -1.0, -1.0])
F32 = np.float32


def rot_expected(r_ned_frd: np.ndarray) -> np.ndarray:
    """Rotation matrix of the published orientation (base_link FLU in ENU)."""
    return C_ENU_NED @ r_ned_frd @ C_FRD_FLU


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


def mavros_q_from_rpy(r, p, y):
    # Eigen: AngleAxis(y, Z) * AngleAxis(p, Y) * AngleAxis(r, X)
    return hamilton(hamilton(q_axis(2, y), q_axis(1, p)), q_axis(0, r))


def mavros_enu_baselink(q_ned_frd):
    ned_enu = mavros_q_from_rpy(math.pi, 0.0, math.pi / 2)
    aircraft_baselink = mavros_q_from_rpy(math.pi, 0.0, 0.0)
    return hamilton(hamilton(ned_enu, q_ned_frd), aircraft_baselink)


def check_orientation(o, r_ned_frd, q_mavros, tol=1e-12):
    from scipy.spatial.transform import Rotation

    got = np.array([o.x, o.y, o.z, o.w])
    assert abs(np.linalg.norm(got) - 1.0) < 1e-12
    r_got = Rotation.from_quat(got).as_matrix()
    assert np.max(np.abs(r_got - rot_expected(r_ned_frd))) < tol, (r_got, rot_expected(r_ned_frd))
    w, x, y, z = q_mavros
    assert np.max(np.abs(got - np.array([x, y, z, w]))) < tol, ("sign or value differs from MAVROS", got, q_mavros)


# roll, pitch, yaw [deg]: level, each axis alone, beyond 90 deg in roll and yaw (inverted,
# heading south-west), a steep climb, and a pitch beyond 90 deg (a non-canonical Euler triple,
# still one rotation).
ATTITUDE_CASES = [
    (0.0, 0.0, 0.0),
    (30.0, 0.0, 0.0),
    (0.0, 20.0, 0.0),
    (0.0, 0.0, 90.0),
    (120.0, 10.0, -135.0),
    (-170.0, -45.0, 200.0),
    (5.0, 80.0, 45.0),
    (0.0, 100.0, 30.0),
    (179.9, -89.9, -179.9),
]


@pytest.fixture
def topics(rclpy_node):
    require_env()
    from morphwing_msgs.msg import Airdata, StatusText, VehicleState
    from sensor_msgs.msg import BatteryState, Imu, NavSatFix, TimeReference
    from std_msgs.msg import Float64

    n = rclpy_node("convert_watcher")
    return {
        "imu": Collector(n, Imu, "/uav/imu/data"),
        "raw": Collector(n, Imu, "/uav/imu/data_raw"),
        "fix": Collector(n, NavSatFix, "/uav/global_position/global"),
        "rel_alt": Collector(n, Float64, "/uav/global_position/rel_alt"),
        "air": Collector(n, Airdata, "/uav/airdata"),
        "bat": Collector(n, BatteryState, "/uav/battery"),
        "text": Collector(n, StatusText, "/uav/statustext"),
        "time": Collector(n, TimeReference, "/uav/time_reference"),
        "state": Collector(n, VehicleState, "/uav/state", latched_qos()),
    }


def send_and_get(veh, col, frame, what):
    n = len(col)
    t0 = time.time_ns()
    veh.send(frame)
    m = col.wait_count(n + 1, 10, what)
    t1 = time.time_ns()
    # Header stamp = the bridge's receive time (system clock).
    if hasattr(m, "header"):
        assert t0 <= ros_time_ns(m.header.stamp) <= t1, (what, t0, ros_time_ns(m.header.stamp), t1)
    return m


def test_imu_navsatfix_airdata_exactly_as_mavros_converts(bridge, topics):
    port = free_port()
    b = bridge("--url", f"udpin:127.0.0.1:{port}", "--no-stream-requests")
    for c in topics.values():
        c.wait_matched()
    veh = UdpVehicle(port)
    enc = Encoder(1, 1)
    m2 = enc.m2

    # The latched state before any HEARTBEAT: not connected.
    s0 = topics["state"].wait_count(1, 10, "the initial state")
    assert not s0.connected and s0.sysid == 1

    # HEARTBEAT -> state: ArduPlane AUTO, armed.
    hb = enc.heartbeat(m2.MAV_TYPE_FIXED_WING, m2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                       m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m2.MAV_MODE_FLAG_SAFETY_ARMED, 10,
                       m2.MAV_STATE_ACTIVE)
    st = send_and_get(veh, topics["state"], hb, "the state after a HEARTBEAT")
    assert st.connected and st.armed and not st.guided and st.mode == "AUTO"
    assert (st.vehicle_type, st.autopilot, st.custom_mode, st.system_status) == (1, 3, 10, 4)
    assert (st.sysid, st.compid) == (1, 1) and st.header.frame_id == "base_link"

    # ATTITUDE before any raw IMU: linear acceleration unknown (covariance[0] = -1).
    r, p, y = (F32(math.radians(v)) for v in ATTITUDE_CASES[0])
    m = send_and_get(veh, topics["imu"], enc.attitude(1000, r, p, y, F32(0.1), F32(-0.2), F32(0.3)), "imu/data")
    assert m.linear_acceleration_covariance[0] == -1.0
    assert (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) == (0.0, 0.0, 0.0)

    # SCALED_IMU (milli-g, mrad/s, FRD) -> imu/data_raw in m/s^2, rad/s, FLU.
    acc_mg, gyro_mrad = (120, -340, -1020), (15, -25, 35)
    raw = send_and_get(veh, topics["raw"], enc.scaled_imu(2000, *acc_mg, *gyro_mrad, 0, 0, 0), "imu/data_raw")
    acc_flu = (acc_mg[0] * G / 1000.0, -(acc_mg[1] * G / 1000.0), -(acc_mg[2] * G / 1000.0))
    assert (raw.linear_acceleration.x, raw.linear_acceleration.y, raw.linear_acceleration.z) == acc_flu
    assert (raw.angular_velocity.x, raw.angular_velocity.y, raw.angular_velocity.z) == (
        gyro_mrad[0] * 1e-3, -(gyro_mrad[1] * 1e-3), -(gyro_mrad[2] * 1e-3))
    assert raw.orientation_covariance[0] == -1.0  # no orientation in data_raw
    assert raw.header.frame_id == "base_link"
    acc_var = 0.0003 * 0.0003  # MAVROS setup_covariance: stdev * stdev on the diagonal
    gyro_var = math.radians(0.02) * math.radians(0.02)
    assert list(raw.linear_acceleration_covariance) == [acc_var, 0, 0, 0, acc_var, 0, 0, 0, acc_var]
    assert list(raw.angular_velocity_covariance) == [gyro_var, 0, 0, 0, gyro_var, 0, 0, 0, gyro_var]

    # ATTITUDE cases -> imu/data: orientation ENU <- FLU, rates FLU, the last raw acceleration.
    from scipy.spatial.transform import Rotation

    for k, (rd, pd, yd) in enumerate(ATTITUDE_CASES):
        r, p, y = (F32(math.radians(v)) for v in (rd, pd, yd))
        rates = (F32(0.01 * (k + 1)), F32(-0.02 * k), F32(0.5 - 0.1 * k))
        m = send_and_get(veh, topics["imu"], enc.attitude(3000 + k, r, p, y, *rates), f"imu/data case {rd, pd, yd}")
        r_ned_frd = Rotation.from_euler("ZYX", [float(y), float(p), float(r)]).as_matrix()
        check_orientation(m.orientation, r_ned_frd, mavros_enu_baselink(mavros_q_from_rpy(float(r), float(p), float(y))))
        assert (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) == (
            float(rates[0]), -float(rates[1]), -float(rates[2]))
        assert (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) == acc_flu
        assert list(m.orientation_covariance) == [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]
        assert m.linear_acceleration_covariance[0] == acc_var
    # Physical sanity of one case, by hand: level, heading east (NED yaw 90 deg) -> the nose
    # (body +x) points along ENU +x, the left wing (body +y) along ENU +y (north).
    m = send_and_get(veh, topics["imu"], enc.attitude(4000, 0, 0, F32(math.pi / 2), 0, 0, 0), "imu/data east")
    rm = Rotation.from_quat([m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w]).as_matrix()
    assert np.allclose(rm @ [1, 0, 0], [1, 0, 0], atol=1e-7) and np.allclose(rm @ [0, 1, 0], [0, 1, 0], atol=1e-7)

    # ATTITUDE_QUATERNION (w, x, y, z of FRD in NED) takes over; ATTITUDE is ignored after it.
    quats = []
    for rd, pd, yd in [(10, 20, 30), (150, -60, -100), (-95, 5, 181)]:
        q = Rotation.from_euler("ZYX", [yd, pd, rd], degrees=True).as_quat()  # x, y, z, w
        quats.append(tuple(F32(v) for v in (q[3], q[0], q[1], q[2])))
    for k, (qw, qx, qy, qz) in enumerate(quats):
        if k == 1:
            veh.send(enc.attitude(5000, 0.3, 0.3, 0.3, 0, 0, 0))  # ignored: the quaternion is preferred
        m = send_and_get(veh, topics["imu"],
                         enc.attitude_quaternion(5000 + k, qw, qx, qy, qz, F32(0.1), F32(0.2), F32(-0.3)),
                         "imu/data from ATTITUDE_QUATERNION")
        qn = np.array([float(qx), float(qy), float(qz), float(qw)])
        r_ned_frd = Rotation.from_quat(qn).as_matrix()  # scipy normalizes; MAVROS does not
        # float32 components are not exactly unit: compare the rotation at float32 precision,
        # the quaternion itself exactly with MAVROS's product of the raw components.
        got = np.array([m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w])
        r_got = Rotation.from_quat(got).as_matrix()
        assert np.max(np.abs(r_got - rot_expected(r_ned_frd))) < 1e-6
        w, x, y, z = mavros_enu_baselink((float(qw), float(qx), float(qy), float(qz)))
        assert np.max(np.abs(got - np.array([x, y, z, w]))) < 1e-15
        assert (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z) == (float(F32(0.1)), -float(F32(0.2)), float(F32(0.3)))

    # HIGHRES_IMU (m/s^2, rad/s, FRD) -> data_raw; SCALED_IMU is ignored after it; imu/data takes
    # its acceleration.
    hacc, hgyro = (F32(1.25), F32(-0.5), F32(-19.6133)), (F32(0.01), F32(-0.02), F32(0.03))
    raw = send_and_get(veh, topics["raw"], enc.highres_imu(6000000, *hacc, *hgyro, 0, 0, 0, 1013.25, 0.5, 100.0, 21.5, 0x3F),
                       "data_raw from HIGHRES_IMU")
    hacc_flu = (float(hacc[0]), -float(hacc[1]), -float(hacc[2]))
    assert (raw.linear_acceleration.x, raw.linear_acceleration.y, raw.linear_acceleration.z) == hacc_flu
    assert (raw.angular_velocity.x, raw.angular_velocity.y, raw.angular_velocity.z) == (
        float(hgyro[0]), -float(hgyro[1]), -float(hgyro[2]))
    n_raw = len(topics["raw"])
    veh.send(enc.scaled_imu(7000, 1, 2, 3, 4, 5, 6, 0, 0, 0))
    m = send_and_get(veh, topics["imu"], enc.attitude_quaternion(7001, *quats[0], 0, 0, 0), "imu/data after HIGHRES_IMU")
    assert len(topics["raw"]) == n_raw, "SCALED_IMU must be ignored once HIGHRES_IMU is seen (MAVROS)"
    assert (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z) == hacc_flu
    # n_z from FLU z: a level aircraft reading -1 g in FRD has n_z = +1 ... here 2 g.
    assert abs(m.linear_acceleration.z / G - 2.0) < 1e-6

    # GPS_RAW_INT (status, MAVLink 2 accuracies) then GLOBAL_POSITION_INT -> NavSatFix, rel_alt.
    veh.send(enc.gps_raw_int(1, 3, 0, 0, 0, 120, 200, 0, 0, 10, 0, 1500, 2500, 0, 0, 0))
    for lat, lon, alt, rel in [(473977418, 85455939, 488123, 12345), (-338688000, -1512093000, -5250, -1000)]:
        n_fix = len(topics["fix"])
        fix = send_and_get(veh, topics["rel_alt"], enc.global_position_int(8000, lat, lon, alt, rel, 0, 0, 0, 0),
                           "rel_alt")
        assert fix.data == rel / 1e3
        f = topics["fix"].wait_count(n_fix + 1, 10, "NavSatFix")
        assert (f.latitude, f.longitude, f.altitude) == (lat / 1e7, lon / 1e7, alt / 1e3)
        assert f.status.status == 0 and f.status.service == 1  # STATUS_FIX, SERVICE_GPS
        assert list(f.position_covariance) == [1.5 ** 2, 0, 0, 0, 1.5 ** 2, 0, 0, 0, 2.5 ** 2]
        assert f.position_covariance_type == 2  # DIAGONAL_KNOWN
        assert f.header.frame_id == "base_link"

    # VFR_HUD -> Airdata: heading [rad] 0 .. 2 pi, throttle 0 .. 1.
    for air, gs, hdg, thr, alt, climb in [(23.5, 25.25, 270, 55, 512.5, -1.25), (0.0, 0.5, 0, 0, -10.0, 0.0),
                                          (40.125, 38.0, 359, 100, 3000.0, 12.5)]:
        a = send_and_get(veh, topics["air"], enc.vfr_hud(air, gs, hdg, thr, alt, climb), "airdata")
        assert (a.airspeed, a.groundspeed, a.altitude, a.climb_rate) == (
            float(F32(air)), float(F32(gs)), float(F32(alt)), float(F32(climb)))
        assert a.heading == math.radians(hdg) % (2 * math.pi)
        assert a.throttle == thr / 100.0

    # SYS_STATUS -> BatteryState (MAVROS: current positive = charging, so discharge is negative).
    bat = send_and_get(veh, topics["bat"], enc.sys_status(0, 0, 0, 500, 16800, 1234, 75, 0, 0, 0, 0, 0, 0),
                       "battery")
    assert bat.voltage == pytest.approx(16.8, abs=1e-6) and bat.current == pytest.approx(-12.34, abs=1e-5)
    assert bat.percentage == pytest.approx(0.75) and bat.present and math.isnan(bat.temperature)

    # STATUSTEXT, SYSTEM_TIME (the vehicle's clock is kept on time_reference).
    t = send_and_get(veh, topics["text"], enc.statustext(m2.MAV_SEVERITY_NOTICE, b"Wing released"), "statustext")
    assert (t.severity, t.text) == (5, "Wing released")
    tr = send_and_get(veh, topics["time"], enc.system_time(1_700_000_000_123_456, 987_654), "time_reference")
    assert ros_time_ns(tr.time_ref) == 1_700_000_000_123_456_000 and tr.source == "fcu"

    # Frames of another system are not converted (they stay on mavlink/from).
    other = Encoder(42, 1)
    n_imu = len(topics["imu"])
    veh.send(other.attitude_quaternion(1, 1, 0, 0, 0, F32(0.7), 0, 0))
    veh.send(enc.attitude_quaternion(9000, *quats[1], 0, 0, 0))
    veh.send(enc.attitude_quaternion(9001, *quats[2], F32(0.25), 0, 0))  # the marker: last one sent
    topics["imu"].wait_count(n_imu + 2, 10, "imu/data of our vehicle")
    time.sleep(0.3)
    got = topics["imu"].all()[n_imu:]
    assert len(got) == 2 and got[-1].angular_velocity.x == 0.25, [g.angular_velocity.x for g in got]
    assert all(g.angular_velocity.x != float(F32(0.7)) for g in got), "a frame of system 42 was converted"
    veh.close()
    assert b.alive()
    assert "restarting the MAVLink link" not in b.log_text(), "the link restarted without a parameter change"


def test_sensor_topics_serve_reliable_and_best_effort_subscribers(bridge, rclpy_node):
    """REP-2003: the node publishes reliable, so a reliable subscriber (which a MAVROS-style best
    effort publisher cannot serve) and a sensor-data subscriber both get the data; with
    `-p sensor_qos:=sensor_data` the node publishes best effort as MAVROS does and a reliable
    subscriber no longer matches."""
    require_env()
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    n = rclpy_node("qos_watcher")
    rel = Collector(n, Imu, "/uav/imu/data")
    be = Collector(n, Imu, "/uav/imu/data", qos_profile_sensor_data)
    port = free_port()
    bridge("--url", f"udpin:127.0.0.1:{port}", "--no-stream-requests")
    rel.wait_matched()
    be.wait_matched()
    veh = UdpVehicle(port)
    enc = Encoder()
    wait_until(lambda: (veh.send(enc.attitude(1, 0.1, 0.2, 0.3, 0, 0, 0)) or True) and len(rel) > 0 and len(be) > 0,
               15, "imu/data on both subscriptions")

    rel2 = Collector(n, Imu, "/other/imu/data")
    be2 = Collector(n, Imu, "/other/imu/data", qos_profile_sensor_data)
    port2 = free_port()
    bridge("--url", f"udpin:127.0.0.1:{port2}", "--no-stream-requests",
           ros=("-r", "__ns:=/other", "-p", "sensor_qos:=sensor_data"))
    be2.wait_matched()
    veh2 = UdpVehicle(port2)
    wait_until(lambda: (veh2.send(enc.attitude(2, 0.1, 0.2, 0.3, 0, 0, 0)) or True) and len(be2) > 0, 15,
               "best-effort imu/data")
    time.sleep(1.0)
    assert len(rel2) == 0 and rel2.sub.get_publisher_count() == 0
    veh.close()
    veh2.close()

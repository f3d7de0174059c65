"""Conversion of pymavlink-encoded frames by morphwing_mavlink equals MAVROS's definition,
computed here independently with numpy (and cross-checked with scipy's rotations)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mwtool import mav, run


def qmul(a, b):
    """Hamilton product of (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def axis(i, angle):
    q = np.zeros(4)
    q[0] = math.cos(angle / 2)
    q[1 + i] = math.sin(angle / 2)
    return q


def rpy(r, p, y):
    """MAVROS quaternion_from_rpy: Rz(y) Ry(p) Rx(r)."""
    return qmul(qmul(axis(2, y), axis(1, p)), axis(0, r))


NED_ENU = rpy(math.pi, 0.0, math.pi / 2)
AIRCRAFT_BASELINK = rpy(math.pi, 0.0, 0.0)


def enu_baselink(q_ned_aircraft):
    return qmul(qmul(NED_ENU, q_ned_aircraft), AIRCRAFT_BASELINK)


def f32(x):
    return float(np.float32(x))


CASES = [  # roll, pitch, yaw [deg]
    (0, 0, 0),
    (30, 0, 0),
    (0, 20, 0),
    (0, 0, 90),
    (10, -15, 135),
    (120, 10, -60),    # roll beyond 90 deg
    (-170, 45, 200),   # inverted, yaw beyond 180
    (5, 89, 10),       # near the pitch singularity
    (100, -30, 359),
]


def by_topic(lines, topic):
    return [l["msg"] for l in lines if l.get("topic") == topic]


def test_attitude_to_imu_data(tmp_path):
    m, buf, _ = mav()
    for i, (r, p, y) in enumerate(CASES):
        m.attitude_send(1000 + i, math.radians(r), math.radians(p), math.radians(y), 0.1, -0.2, 0.3)
    f = tmp_path / "att.bin"
    f.write_bytes(bytes(buf.data))
    lines, _ = run("convert", f)
    imus = by_topic(lines, "imu/data")
    assert len(imus) == len(CASES)
    from scipy.spatial.transform import Rotation as R

    for (r, p, y), msg in zip(CASES, imus):
        rr, pp, yy = (f32(math.radians(v)) for v in (r, p, y))
        want = enu_baselink(rpy(rr, pp, yy))
        o = msg["orientation"]
        got = np.array([o["w"], o["x"], o["y"], o["z"]])
        assert np.allclose(got, want, atol=1e-12), (r, p, y, got, want)
        # Independent check of the meaning: the body FLU axes in ENU.
        rot = R.from_quat([o["x"], o["y"], o["z"], o["w"]]).as_matrix()
        ned_body = R.from_euler("ZYX", [yy, pp, rr]).as_matrix()  # FRD -> NED
        T = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])         # NED -> ENU
        F = np.diag([1, -1, -1])                                 # FLU -> FRD
        assert np.allclose(rot, T @ ned_body @ F, atol=1e-9)
        av = msg["angular_velocity"]
        assert (av["x"], av["y"], av["z"]) == (f32(0.1), -f32(-0.2), -f32(0.3))
        assert msg["orientation_covariance"] == [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0]
        s = math.radians(0.02) ** 2
        assert msg["angular_velocity_covariance"] == pytest.approx([s, 0, 0, 0, s, 0, 0, 0, s], rel=1e-15)
        # No acceleration received yet: marked unknown (MAVROS).
        assert msg["linear_acceleration_covariance"][0] == -1
        assert msg["header"]["frame_id"] == "base_link"


def test_attitude_quaternion_highres_scaled_imu(tmp_path):
    m, buf, m2 = mav()
    qs = []
    for (r, p, y) in CASES[:5]:
        q = rpy(math.radians(r), math.radians(p), math.radians(y))
        qs.append([f32(v) for v in q])
        m.attitude_quaternion_send(5, *qs[-1], 0.01, 0.02, 0.03)
    # ATTITUDE after ATTITUDE_QUATERNION is ignored (MAVROS).
    m.attitude_send(6, 1.0, 1.0, 1.0, 0, 0, 0)
    m.highres_imu_send(7, 0.5, -0.25, -9.75, 0.01, 0.02, -0.03, 0, 0, 0, 0, 0, 0, 0, 0x3F)
    m.scaled_imu_send(8, 100, -200, -1000, 10, 20, -30, 0, 0, 0)  # ignored: HIGHRES_IMU seen
    m.attitude_quaternion_send(9, *qs[0], 0, 0, 0)
    f = tmp_path / "q.bin"
    f.write_bytes(bytes(buf.data))
    lines, _ = run("convert", f)
    imus = by_topic(lines, "imu/data")
    assert len(imus) == 6
    for q, msg in zip(qs, imus):
        o = msg["orientation"]
        want = enu_baselink(np.array(q))
        assert np.allclose([o["w"], o["x"], o["y"], o["z"]], want, atol=1e-12)
    raw = by_topic(lines, "imu/data_raw")
    assert len(raw) == 1
    la, av = raw[0]["linear_acceleration"], raw[0]["angular_velocity"]
    assert (la["x"], la["y"], la["z"]) == (0.5, 0.25, 9.75)
    assert (av["x"], av["y"], av["z"]) == (f32(0.01), -f32(0.02), f32(0.03))
    assert raw[0]["orientation_covariance"][0] == -1
    assert raw[0]["linear_acceleration_covariance"][0] == pytest.approx(0.0003 ** 2)
    # imu/data after the raw sample carries its acceleration with a known covariance.
    last = imus[-1]
    assert last["linear_acceleration"] == {"x": 0.5, "y": 0.25, "z": 9.75}
    assert last["linear_acceleration_covariance"][0] == pytest.approx(0.0003 ** 2)

    # SCALED_IMU alone: milli-g and milli-rad/s.
    m, buf, _ = mav()
    m.scaled_imu_send(8, 100, -200, -1000, 10, 20, -30, 0, 0, 0)
    f.write_bytes(bytes(buf.data))
    lines, _ = run("convert", f)
    raw = by_topic(lines, "imu/data_raw")
    la, av = raw[0]["linear_acceleration"], raw[0]["angular_velocity"]
    g = 9.80665 / 1000
    assert la == pytest.approx({"x": 100 * g, "y": 200 * g, "z": 1000 * g}, rel=1e-15)
    assert av == pytest.approx({"x": 0.01, "y": -0.02, "z": 0.03}, rel=1e-15)


def test_global_position_airdata_battery_statustext_state(tmp_path):
    m, buf, m2 = mav()
    m.heartbeat_send(m2.MAV_TYPE_FIXED_WING, m2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                     m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | m2.MAV_MODE_FLAG_SAFETY_ARMED, 10, m2.MAV_STATE_ACTIVE)
    # time_usec, fix_type (3D), lat, lon, alt, eph, epv, vel, cog, sats, alt_ellipsoid, h_acc, v_acc
    m.gps_raw_int_send(1, 3, 0, 0, 0, 120, 250, 0, 0, 12, 0, 1500, 2500, 0, 0)
    m.global_position_int_send(2, -357654321, 1481234567, 1234567, 98765, 100, 200, -300, 27000)
    m.vfr_hud_send(21.5, 23.25, 270, 42, 1234.5, -1.5)
    m.sys_status_send(0, 0, 0, 500, 12345, 1500, 76, 0, 0, 0, 0, 0, 0)
    m.statustext_send(m2.MAV_SEVERITY_NOTICE, b"Wing released")
    m.named_value_int_send(5000, b"WING_REL", 1)
    m.named_value_int_send(5000, b"WING_REL", 1)  # repeat of the same release
    m.named_value_int_send(9000, b"WING_REL", 1)  # a second release
    f = tmp_path / "gp.bin"
    f.write_bytes(bytes(buf.data))
    lines, _ = run("convert", f)
    st = by_topic(lines, "state")[0]
    assert (st["connected"], st["armed"], st["guided"], st["mode"]) == (True, True, False, "AUTO")
    assert (st["vehicle_type"], st["autopilot"], st["sysid"], st["compid"]) == (1, 3, 1, 1)
    fix = by_topic(lines, "global_position/global")[0]
    assert fix["latitude"] == -357654321 / 1e7 and fix["longitude"] == 1481234567 / 1e7
    assert fix["altitude"] == 1234.567  # AMSL (no geoid grid): see crates/mavlink-link geoid.rs
    assert fix["status"] == {"status": 0, "service": 1}
    # MAVLink 2 with h_acc / v_acc: diagonal known, from the accuracies [mm].
    assert fix["position_covariance"] == pytest.approx([1.5 ** 2, 0, 0, 0, 1.5 ** 2, 0, 0, 0, 2.5 ** 2])
    assert fix["position_covariance_type"] == 2
    assert by_topic(lines, "global_position/rel_alt")[0]["data"] == 98.765
    ad = by_topic(lines, "airdata")[0]
    assert ad["airspeed"] == 21.5 and ad["groundspeed"] == 23.25 and ad["climb_rate"] == -1.5
    assert ad["heading"] == pytest.approx(math.radians(270), rel=1e-15)
    assert ad["throttle"] == 0.42 and ad["altitude"] == 1234.5
    bat = by_topic(lines, "battery")[0]
    assert bat["voltage"] == pytest.approx(12.345) and bat["current"] == pytest.approx(-15.0)
    assert bat["percentage"] == pytest.approx(0.76) and bat["present"] is True
    txt = by_topic(lines, "statustext")[0]
    assert (txt["severity"], txt["text"]) == (5, "Wing released")
    assert len(by_topic(lines, "/wing/release")) == 2
    frames = by_topic(lines, "mavlink/from")
    assert len(frames) == 9
    assert bytes(frames[0]["data"]) == bytes(buf.data[: len(frames[0]["data"])])


def test_mavlink1_frames_convert_the_same(tmp_path):
    m, buf, _ = mav()
    m.attitude_send(1, 0.3, -0.2, 2.5, 0, 0, 0, force_mavlink1=True)
    f = tmp_path / "v1.bin"
    f.write_bytes(bytes(buf.data))
    assert buf.data[0] == 0xFE
    lines, _ = run("convert", f)
    o = by_topic(lines, "imu/data")[0]["orientation"]
    want = enu_baselink(rpy(f32(0.3), f32(-0.2), f32(2.5)))
    assert np.allclose([o["w"], o["x"], o["y"], o["z"]], want, atol=1e-12)
    assert by_topic(lines, "mavlink/from")[0]["version"] == 1


def test_frames_of_other_systems_are_kept_raw_but_not_converted(tmp_path):
    m1, buf, _ = mav(sysid=1)
    m2_, buf2, _ = mav(sysid=42)
    m2_.attitude_send(1, 1.0, 0.5, 0.2, 0, 0, 0)  # another system
    m1.attitude_send(2, 0.1, 0.2, 0.3, 0, 0, 0)   # the target
    f = tmp_path / "two.bin"
    f.write_bytes(bytes(buf2.data) + bytes(buf.data))
    lines, _ = run("convert", f)
    assert [l["msg"]["sysid"] for l in lines if l["topic"] == "mavlink/from"] == [42, 1]
    imus = by_topic(lines, "imu/data")
    assert len(imus) == 1
    want = enu_baselink(rpy(f32(0.1), f32(0.2), f32(0.3)))
    o = imus[0]["orientation"]
    assert np.allclose([o["w"], o["x"], o["y"], o["z"]], want, atol=1e-12)
    link = [l for l in lines if l["topic"] == "link"][0]["msg"]
    assert sorted(p["sysid"] for p in link["peers"]) == [1, 42]


def test_battery_status_replaces_sys_status(tmp_path):
    m, buf, m2 = mav()
    m.sys_status_send(0, 0, 0, 500, 16000, 1000, 80, 0, 0, 0, 0, 0, 0)
    cells = [4100, 4050, 4000, 3950] + [65535] * 6
    m.battery_status_send(0, m2.MAV_BATTERY_FUNCTION_ALL, m2.MAV_BATTERY_TYPE_LIPO, 2345, cells,
                          1234, 500, 100, 67, 600, m2.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0)
    m.sys_status_send(0, 0, 0, 500, 16000, 1000, 80, 0, 0, 0, 0, 0, 0)  # ignored now
    f = tmp_path / "bat.bin"
    f.write_bytes(bytes(buf.data))
    lines, _ = run("convert", f)
    bats = by_topic(lines, "battery")
    assert len(bats) == 2
    assert bats[0]["voltage"] == pytest.approx(16.0) and bats[0]["current"] == pytest.approx(-10.0)
    b = bats[1]
    assert b["cell_voltage"] == pytest.approx([4.1, 4.05, 4.0, 3.95])
    assert b["voltage"] == pytest.approx(16.1)
    assert b["temperature"] == pytest.approx(23.45)
    assert b["current"] == pytest.approx(-12.34)
    assert b["percentage"] == pytest.approx(0.67)
    assert (b["power_supply_technology"], b["power_supply_health"], b["present"]) == (3, 1, True)


def test_mode_names_match_pymavlink(tmp_path):
    from pymavlink import mavutil

    m, buf, m2 = mav()
    cases = []
    for mav_type, table in ((m2.MAV_TYPE_FIXED_WING, mavutil.mode_mapping_apm),
                            (m2.MAV_TYPE_VTOL_TILTROTOR, mavutil.mode_mapping_apm),
                            (m2.MAV_TYPE_QUADROTOR, mavutil.mode_mapping_acm)):
        for custom, name in table.items():
            m.heartbeat_send(mav_type, m2.MAV_AUTOPILOT_ARDUPILOTMEGA, m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                             custom, m2.MAV_STATE_ACTIVE)
            cases.append(name)
    f = tmp_path / "modes.bin"
    f.write_bytes(bytes(buf.data))
    lines, _ = run("convert", f)
    assert [s["mode"] for s in by_topic(lines, "state")] == cases

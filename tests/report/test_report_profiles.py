"""The report on the simulated UAV's flights (`morphwing node uav-sim --batch-tlog`, converted by
the bridge's own offline conversion): the default profile reaches +2.5 g and -1 g and exceeds
nothing (the paper's flight test, sect. 5); the exceedance profile's +2.8 g pull-up is found as
one LIMIT_EXCEEDED episode with its peak. And the same through a bag written by an independent
writer (Python mcap-ros2-support) with the wing deployment, vehicle and link topics: the
report's deployment, vehicle and link sections are those of the messages."""

from __future__ import annotations

import json
import subprocess

import pytest
from report_helpers import G0, T0, imu_dict, n_profile, report, rosbag2_schema

TOL = 0.05


@pytest.fixture(scope="module")
def flights(morphwing_bin, tmp_path_factory):
    d = tmp_path_factory.mktemp("flights")
    out = {}
    for prof in ["default", "exceedance"]:
        p = d / f"{prof}.tlog"
        r = subprocess.run([str(morphwing_bin), "node", "uav-sim", "--batch-tlog", str(p), "--profile", prof],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, f"uav-sim --batch-tlog {prof}: {r.stderr[-3000:]}"
        out[prof] = p
    return out


def test_default_profile_reaches_the_limits_and_exceeds_nothing(flights, morphwing_bin):
    obj, err, rc = report(morphwing_bin, flights["default"])
    assert rc == 0, err
    assert abs(obj["n_max"] - 2.5) <= TOL, obj["n_max"]
    assert abs(obj["n_min"] + 1.0) <= TOL, obj["n_min"]
    assert obj["events_by_kind"]["LIMIT_EXCEEDED"] == 0
    assert obj["events_by_kind"]["ULTIMATE_EXCEEDED"] == 0
    assert obj["events_by_kind"]["CRITICAL"] == 0
    assert obj["vehicle"]["vehicle_type_name"] == "FIXED_WING"
    assert obj["link"]["frames_lost"] == 0 and obj["link"]["crc_errors"] == 0


def test_exceedance_profile_event_with_its_peak(flights, morphwing_bin):
    obj, err, rc = report(morphwing_bin, flights["exceedance"])
    assert rc == 0, err
    lim = [e for e in obj["events"] if e["kind"] == "LIMIT_EXCEEDED"]
    assert len(lim) == 1, lim
    e = lim[0]
    assert abs(e["peak_n_z"] - 2.8) <= TOL and e["limit_g"] == 2.5
    assert e["start_s"] < e["peak_time_s"] < e["end_s"]
    assert obj["t_n_max_s"] == e["peak_time_s"]
    assert obj["min_margin_of_safety"] < 0


def test_bag_from_an_independent_writer_with_deployment_vehicle_and_link(tmp_path, morphwing_bin):
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    p = tmp_path / "flight.mcap"
    nan = float("nan")
    count = 2000
    ns = [T0 + i * 10_000_000 for i in range(count)]
    n = n_profile(count, peak=2.5, trough=-1.0)
    release = T0 + 2_000_000_000
    lock_times = [0.101, 0.122, 0.143, 0.164, 0.185]
    with open(p, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        s_imu = w.register_msgdef("sensor_msgs/msg/Imu", rosbag2_schema("sensor_msgs/msg/Imu"))
        s_dep = w.register_msgdef("morphwing_msgs/msg/WingDeploymentState",
                                  rosbag2_schema("morphwing_msgs/msg/WingDeploymentState"))
        s_lock = w.register_msgdef("morphwing_msgs/msg/LockStatus", rosbag2_schema("morphwing_msgs/msg/LockStatus"))
        s_state = w.register_msgdef("morphwing_msgs/msg/VehicleState", rosbag2_schema("morphwing_msgs/msg/VehicleState"))
        s_link = w.register_msgdef("morphwing_msgs/msg/LinkStatus", rosbag2_schema("morphwing_msgs/msg/LinkStatus"))

        def hdr(t):
            return {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "x"}

        events = []
        for t, v in zip(ns, n):
            events.append((t, "/uav/imu/data", s_imu, imu_dict(t, v)))
        for k in range(300):  # 0.3 s of deployment at 1 kHz
            t = release + k * 1_000_000
            ts = k * 1e-3
            units = []
            for i, lt in enumerate(lock_times):
                theta = max(0.0, 1.5707963 * (1 - ts / lt))
                locked = ts >= lt
                units.append({"index": i + 1, "theta": theta, "theta_rate": -1.0, "rib_spacing": 0.1,
                              "lock_state": 1 if locked else 0, "lock_time": lt if locked else nan,
                              "lock_kinetic_energy": 0.01 * (i + 1) if locked else nan})
            phase = 2 if ts >= lock_times[-1] else 1
            events.append((t, "/wing/deployment_state", s_dep, {
                "header": hdr(t), "phase": phase, "time_since_release": ts, "morphing_segment_length": 0.6,
                "semi_span": 1.0, "span_ratio": 1.4, "model": "coupled", "units": units}))
        t_lock = release + 185_000_000
        events.append((t_lock, "/wing/lock_status", s_lock, {
            "header": hdr(t_lock), "unit_count": 5, "locked_count": 5, "released": True, "all_locked": True,
            "lock_state": [1] * 5, "lock_time": lock_times, "lock_kinetic_energy": [0.01 * (i + 1) for i in range(5)],
            "snap_fit_energy": [0.02] * 5}))
        events.append((T0 + 5, "/uav/state", s_state, {
            "header": hdr(T0), "connected": True, "armed": True, "guided": False, "mode": "FBWA", "base_mode": 209,
            "custom_mode": 5, "system_status": 4, "vehicle_type": 1, "autopilot": 3, "mavlink_version": 3,
            "sysid": 1, "compid": 1}))
        for k, t in enumerate(range(T0, ns[-1], 1_000_000_000)):
            events.append((t + 7, "/uav/link", s_link, {
                "header": hdr(t), "url": "udpin:0.0.0.0:14550", "connected": True, "heartbeat_age": 0.5,
                "reconnects": 0, "frames_received": 1000 * (k + 1), "frames_lost": 3 * k, "loss_fraction": 0.001,
                "crc_errors": k, "parse_errors": 2, "unknown_msgids": 0, "signature_errors": 0,
                "bytes_received": 40000 * (k + 1), "receive_rate": 1000.0, "byte_rate": 40000.0, "peers": []}))
        events.sort(key=lambda e: e[0])
        for t, topic, sch, msg in events:
            w.write_message(topic, sch, msg, log_time=t, publish_time=t)
        w.finish()
    out = tmp_path / "rep"
    obj, err, rc = report(morphwing_bin, p, "--out", out)
    assert rc == 0, err
    assert obj["samples"] == count
    assert abs(obj["n_max"] - 2.5) < 1e-9 and abs(obj["n_min"] + 1.0) < 1e-3
    assert obj["events_by_kind"]["LIMIT_EXCEEDED"] == 0
    d = obj["deployment"]
    assert d["unit_count"] == 5 and d["all_locked"] and d["phase"] == "DEPLOYED_LOCKED"
    assert [u["lock_time_s"] for u in d["units"]] == lock_times
    assert [u["lock_kinetic_energy_j"] for u in d["units"]] == pytest.approx([0.01 * (i + 1) for i in range(5)])
    assert d["fully_deployed_time_s"] == 0.185
    assert d["release_time_ns"] == release and d["release_time_rel_s"] == pytest.approx(2.0)
    assert obj["vehicle"]["mode"] == "FBWA" and obj["vehicle"]["autopilot_name"] == "ARDUPILOTMEGA"
    last = max(range(T0, ns[-1], 1_000_000_000))
    k = (last - T0) // 1_000_000_000
    assert obj["link"]["frames_received"] == 1000 * (k + 1) and obj["link"]["crc_errors"] == k
    assert (out / "deployment.svg").stat().st_size > 1000
    md = (out / "report.md").read_text()
    assert "All units locked 0.1850 s after release." in md
    assert "![Deployment angles against time with the lock instants](deployment.svg)" in md
    assert json.loads((out / "report.json").read_text())["deployment"]["units"][4]["snap_fit_energy_j"] == 0.02

"""The node against the simulated UAV (`morphwing node uav-sim`), with rclpy as the ROS 2 peer
and pymavlink as the ground station on `--gcs`: heartbeat and telemetry, stream requests
honoured, the deploy service releasing the wing, and the default flight's load factor from
/uav/imu/data reaching +2.5 g and -1 g within 0.05 g."""

from __future__ import annotations

import signal
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from bridgehelp import G, Collector, bridge, free_port, latched_qos  # noqa: F401 (fixture)
from conftest import require_env, wait_until


class Sim:
    def __init__(self, binary, *args):
        self.log = tempfile.NamedTemporaryFile(prefix="uav_sim_", suffix=".log", delete=False)
        self.proc = subprocess.Popen([str(binary), "node", "uav-sim", *map(str, args)], stdout=self.log,
                                     stderr=self.log)

    def log_text(self):
        self.log.flush()
        return Path(self.log.name).read_text(errors="replace")

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def sim(morphwing_bin):
    sims = []

    def start(*args):
        s = Sim(morphwing_bin, *args)
        sims.append(s)
        return s

    yield start
    for s in sims:
        s.stop()


def test_uavsim_telemetry_gcs_forwarding_stream_requests_and_deploy(bridge, sim, rclpy_node):
    require_env()
    from morphwing_msgs.msg import LinkStatus, VehicleState
    from pymavlink import mavutil
    from sensor_msgs.msg import Imu, NavSatFix
    from std_msgs.msg import Empty
    from std_srvs.srv import Trigger

    port, gport = free_port(), free_port()
    s = sim("--url", f"udpin:127.0.0.1:{port}", "--start", "immediately")
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gport}", source_system=255, source_component=190,
                                     dialect="ardupilotmega")
    n = rclpy_node("uavsim_watch")
    state = Collector(n, VehicleState, "/uav/state", latched_qos())
    imu = Collector(n, Imu, "/uav/imu/data")
    fix = Collector(n, NavSatFix, "/uav/global_position/global")
    link = Collector(n, LinkStatus, "/uav/link")
    rel = Collector(n, Empty, "/wing/release")
    bridge("--url", f"udpout:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gport}")
    wait_until(lambda: state.last() is not None and state.last().connected, 30,
               "uav-sim's HEARTBEAT on /uav/state\n" + s.log_text()[-2000:])
    st = state.last()
    assert (st.sysid, st.compid, st.vehicle_type, st.autopilot) == (1, 1, 1, 3)  # fixed wing, ArduPilot
    imu.wait_count(20, 15, "imu/data from uav-sim")
    fix.wait_count(3, 15, "NavSatFix from uav-sim")
    assert -90 <= fix.last().latitude <= 90 and fix.last().status.status == 0

    # The ground station on --gcs sees the vehicle's heartbeat and telemetry, and its command
    # reaches the vehicle (the vehicle's ACK comes back to it).
    seen, ack = set(), None
    end = time.monotonic() + 10
    sent = False
    while time.monotonic() < end and (ack is None or not {"HEARTBEAT", "ATTITUDE", "GLOBAL_POSITION_INT"} <= seen):
        m = gcs.recv_match(blocking=True, timeout=0.1)
        if m is None or m.get_type() == "BAD_DATA":
            continue
        if m.get_srcSystem() == 1:
            seen.add(m.get_type())
        if not sent:
            gcs.mav.command_long_send(1, 1, 510, 0, 30, 0, 0, 0, 0, 0, 0)  # GET_MESSAGE_INTERVAL ATTITUDE
            sent = True
        if m.get_type() == "COMMAND_ACK" and m.command == 510:
            ack = m
    assert {"HEARTBEAT", "ATTITUDE", "GLOBAL_POSITION_INT", "HIGHRES_IMU"} <= seen, seen
    assert ack is not None and ack.result == 0 and ack.target_system == 255

    # Our stream requests are honoured: ATTITUDE at 50 Hz (uav-sim's default is 25 Hz).
    def att_rate():
        lk = link.last()
        if lk is None:
            return None
        for p in lk.peers:
            if (p.sysid, p.compid) == (1, 1) and 30 in p.msg_ids:
                return p.msg_rates[list(p.msg_ids).index(30)]
        return None

    wait_until(lambda: (att_rate() or 0) > 45, 20, f"ATTITUDE at the requested 50 Hz (now {att_rate()})")
    assert att_rate() < 55
    assert "SET_MESSAGE_INTERVAL" in s.log_text() or "REQUEST_DATA_STREAM" in s.log_text()

    # The deploy service releases the wing; /wing/release once; a second deploy is refused.
    cli = n.create_client(Trigger, "/uav/cmd/deploy_wing")
    assert cli.wait_for_service(timeout_sec=20)
    fut = cli.call_async(Trigger.Request())
    wait_until(fut.done, 20, "the deploy answer")
    assert fut.result().success, fut.result().message
    rel.wait_count(1, 15, "/wing/release after the deploy command")
    fut = cli.call_async(Trigger.Request())
    wait_until(fut.done, 20, "the second deploy answer")
    assert not fut.result().success and "DENIED" in fut.result().message
    time.sleep(2.5)  # uav-sim repeats the announcement every second
    assert len(rel) == 1
    gcs.close()


def test_default_flight_load_factor_from_imu_data(bridge, sim, rclpy_node):
    """The default profile flown at 10x through the node: n_z = linear_acceleration.z / g of
    /uav/imu/data (body FLU, specific force) reaches +2.5 g and -1.0 g within 0.05 g; one
    /wing/release. About 25 s."""
    require_env()
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Empty

    from diagnostic_msgs.msg import DiagnosticArray
    from morphwing_msgs.msg import LinkStatus

    from bridgehelp import diag_values

    n = rclpy_node("loads_watch")
    diag = Collector(n, DiagnosticArray, "/diagnostics")
    imu = Collector(n, Imu, "/uav/imu/data")
    rel = Collector(n, Empty, "/wing/release")
    link = Collector(n, LinkStatus, "/uav/link")
    port = free_port()
    # The bridge first, the vehicle once the bridge publishes to us: the flight starts at the
    # bridge's first HEARTBEAT, so it must not start while the bridge's writers are still
    # discovering our readers (they would publish the pull-up to nobody). At 4x (about 33 s;
    # IMU at 200 Hz) a Python subscriber keeps up with the keep-last-10 sensor topics; at 10x
    # (500 Hz) it falls behind on this 2-core machine and DDS replaces what it has not taken.
    b = bridge("--url", f"udpout:127.0.0.1:{port}")
    imu.wait_matched()
    rel.wait_matched()
    link.wait_count(1, 30, "the first /uav/link (the bridge has discovered our readers)")
    s = sim("--url", f"udpin:127.0.0.1:{port}", "--speedup", "4", "--exit-after-landing", "--linger", "2")
    try:
        s.proc.wait(timeout=240)
    except subprocess.TimeoutExpired:
        pytest.fail("uav-sim did not land within 240 s:\n" + s.log_text()[-3000:])
    assert s.proc.returncode == 0, s.log_text()[-3000:]
    # The executor may still be working through what DDS delivered: wait until the count holds
    # still for 2 s (at most 60 s), not a fixed time.
    deadline, last, still = time.monotonic() + 60, -1, time.monotonic()
    while time.monotonic() < deadline:
        n_now = len(imu)
        if n_now != last:
            last, still = n_now, time.monotonic()
        elif time.monotonic() - still > 2.0:
            break
        time.sleep(0.1)
    nz = [m.linear_acceleration.z / G for m in imu.all()]
    pub = diag_values(diag.last(), "ROS publishing")[0] if diag.last() is not None else None
    assert len(nz) > 2000, f"only {len(nz)} /uav/imu/data messages; publishing {pub}\n{b.log_text()[-2000:]}"
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in imu.all()]
    gaps = sorted(((b - a), a - stamps[0]) for a, b in zip(stamps, stamps[1:]))[-5:]
    assert abs(max(nz) - 2.5) <= 0.05, f"max {max(nz)}, {len(nz)} samples, largest stamp gaps (s, at s) {gaps}; publishing {pub}"
    assert abs(min(nz) + 1.0) <= 0.05, min(nz)
    assert len(rel) == 1

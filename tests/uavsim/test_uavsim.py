"""The simulated UAV (morphwing_uav_sim) against pymavlink as the independent MAVLink peer.

Builds `cargo build --release -p morphwing_uav_sim --examples` once and runs the example binary
`uav_sim` (what `morphwing node uav-sim` runs) on localhost ports. Run with
`. tests/setup-env.sh && pytest tests/uavsim`.
"""

import math
import os
import signal
import socket
import struct
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
try:
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as mav
except ImportError as e:  # pragma: no cover - environment problem, reported as such
    raise RuntimeError(
        f"pymavlink is missing ({e}): run the tests after `. tests/setup-env.sh` (tests/requirements.txt)"
    ) from e

# Not resolved: the repository is the one this file was found in (symlinked checkouts included).
REPO = Path(os.path.abspath(__file__)).parent.parent.parent
G = 9.80665

# Default stream rates of the vehicle (nodes/uav-sim/src/streams.rs), Hz.
DEFAULT_RATES = {
    "HEARTBEAT": 1,
    "SYS_STATUS": 2,
    "SYSTEM_TIME": 1,
    "GPS_RAW_INT": 5,
    "SCALED_IMU": 50,
    "SCALED_PRESSURE": 10,
    "ATTITUDE": 25,
    "ATTITUDE_QUATERNION": 25,
    "LOCAL_POSITION_NED": 10,
    "GLOBAL_POSITION_INT": 10,
    "VFR_HUD": 10,
    "HIGHRES_IMU": 50,
    "BATTERY_STATUS": 1,
}


@pytest.fixture(scope="session")
def uav_sim_bin():
    from conftest import built

    return built("morphwing_uav_sim", example="uav_sim")


def free_port(kind=socket.SOCK_DGRAM):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Sim:
    """A running uav_sim process with its log in a temporary file."""

    def __init__(self, binary, *args):
        self.log = tempfile.NamedTemporaryFile(prefix="uav_sim_", suffix=".log", delete=False)
        self.proc = subprocess.Popen([str(binary), *args], stdout=self.log, stderr=self.log)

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
def start_sim(uav_sim_bin):
    sims = []

    def start(*args):
        s = Sim(uav_sim_bin, *args)
        sims.append(s)
        return s

    yield start
    for s in sims:
        s.stop()


def gcs_udp(port):
    """pymavlink as a ground station sending to the vehicle's udpin port."""
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=255, source_component=190, dialect="ardupilotmega"
    )
    return conn


def hello(conn):
    conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def collect(conn, seconds, keep_alive=True):
    """All messages received for `seconds` of wall time (sending a GCS heartbeat every second)."""
    out = []
    end = time.monotonic() + seconds
    next_hb = 0.0
    while time.monotonic() < end:
        if keep_alive and time.monotonic() >= next_hb:
            hello(conn)
            next_hb = time.monotonic() + 1.0
        m = conn.recv_match(blocking=True, timeout=0.1)
        if m is not None and m.get_type() != "BAD_DATA":
            out.append(m)
    return out


def wait_for(conn, mtype, timeout, cond=lambda m: True, keep_alive=True):
    end = time.monotonic() + timeout
    next_hb = 0.0
    while time.monotonic() < end:
        if keep_alive and time.monotonic() >= next_hb:
            hello(conn)
            next_hb = time.monotonic() + 1.0
        m = conn.recv_match(type=mtype, blocking=True, timeout=0.1)
        if m is not None and cond(m):
            return m
    return None


def drain(conn):
    """Discards what is already queued (sent before a rate change took effect)."""
    while conn.recv_match(blocking=False) is not None:
        pass


def vehicle_time_s(m):
    if hasattr(m, "time_boot_ms"):
        return m.time_boot_ms / 1000.0
    if hasattr(m, "time_usec"):
        return m.time_usec / 1e6
    return None


def rate_on_vehicle_clock(msgs, mtype):
    ts = [vehicle_time_s(m) for m in msgs if m.get_type() == mtype]
    ts = [t for t in ts if t is not None]
    if len(ts) < 3:
        return None
    return (len(ts) - 1) / (ts[-1] - ts[0])


def command_ack(conn, command, params, timeout=5.0):
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, command, 0, *p)
    return wait_for(conn, "COMMAND_ACK", timeout, lambda m: m.command == command)


# ----------------------------------------------------------------------------------------------


def test_udpin_heartbeat_and_every_message_at_its_rate(start_sim):
    port = free_port()
    sim = start_sim("--url", f"udpin:127.0.0.1:{port}", "--start", "immediately")
    conn = gcs_udp(port)
    hb = wait_for(conn, "HEARTBEAT", 15)
    assert hb is not None, "no HEARTBEAT from uav-sim over udpin:\n" + sim.log_text()
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.type == mav.MAV_TYPE_FIXED_WING
    assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert hb.mavlink_version == 3
    assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    t0 = time.monotonic()
    msgs = collect(conn, 6.0)
    wall = time.monotonic() - t0
    for name, hz in DEFAULT_RATES.items():
        got = [m for m in msgs if m.get_type() == name]
        assert got, f"no {name} received in {wall:.1f} s"
        # Wall-clock rate, generous (the machine is shared).
        wall_rate = len(got) / wall
        assert 0.6 * hz <= wall_rate <= 1.4 * hz + 0.5, f"{name}: {wall_rate:.2f} Hz on the wall clock, want {hz}"
        # On the vehicle's own clock the schedule is exact.
        r = rate_on_vehicle_clock(msgs, name)
        if r is not None:
            assert abs(r - hz) <= 0.05 * hz + 0.05, f"{name}: {r:.3f} Hz on the vehicle clock, want {hz}"
    # MAVLink 2 framing throughout, unsigned.
    assert all(m.get_msgbuf()[0] == 0xFD and m.get_msgbuf()[2] == 0 for m in msgs)


def test_tcpin_serves_a_pymavlink_client(start_sim):
    port = free_port(socket.SOCK_STREAM)
    sim = start_sim("--url", f"tcpin:127.0.0.1:{port}", "--start", "immediately")
    conn = None
    end = time.monotonic() + 20
    while conn is None and time.monotonic() < end:
        try:
            conn = mavutil.mavlink_connection(
                f"tcp:127.0.0.1:{port}", source_system=255, source_component=190, dialect="ardupilotmega",
                retries=0,
            )
        except Exception:
            time.sleep(0.2)
    assert conn is not None, "could not connect to tcpin:\n" + sim.log_text()
    hb = wait_for(conn, "HEARTBEAT", 10)
    assert hb is not None and hb.type == mav.MAV_TYPE_FIXED_WING, sim.log_text()
    msgs = collect(conn, 2.5)
    types = {m.get_type() for m in msgs}
    for name in ["ATTITUDE", "HIGHRES_IMU", "SCALED_IMU", "GLOBAL_POSITION_INT", "VFR_HUD", "SYS_STATUS"]:
        assert name in types, f"{name} missing over TCP"
    # Commands work over TCP too.
    ack = command_ack(conn, mav.MAV_CMD_REQUEST_MESSAGE, [mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION])
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    av = wait_for(conn, "AUTOPILOT_VERSION", 5)
    assert av is not None and av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_set_message_interval_changes_the_rate(start_sim):
    port = free_port()
    start_sim("--url", f"udpin:127.0.0.1:{port}", "--start", "immediately")
    conn = gcs_udp(port)
    assert wait_for(conn, "HEARTBEAT", 15) is not None
    att = mavutil.mavlink.MAVLINK_MSG_ID_ATTITUDE
    # 5 Hz.
    ack = command_ack(conn, mav.MAV_CMD_SET_MESSAGE_INTERVAL, [att, 200000])
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    time.sleep(0.3)
    drain(conn)
    msgs = collect(conn, 3.0)
    r = rate_on_vehicle_clock(msgs, "ATTITUDE")
    assert r is not None and abs(r - 5.0) < 0.3, f"ATTITUDE at {r} Hz after asking for 5 Hz"
    # The others keep their rates.
    r_imu = rate_on_vehicle_clock(msgs, "HIGHRES_IMU")
    assert r_imu is not None and abs(r_imu - 50.0) < 2.5
    # GET_MESSAGE_INTERVAL reports it.
    conn.mav.command_long_send(1, 1, mav.MAV_CMD_GET_MESSAGE_INTERVAL, 0, att, 0, 0, 0, 0, 0, 0)
    mi = wait_for(conn, "MESSAGE_INTERVAL", 5, lambda m: m.message_id == att)
    assert mi is not None and mi.interval_us == 200000
    # -1 stops it.
    ack = command_ack(conn, mav.MAV_CMD_SET_MESSAGE_INTERVAL, [att, -1])
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    time.sleep(0.3)
    drain(conn)
    msgs = collect(conn, 1.5)
    assert not [m for m in msgs if m.get_type() == "ATTITUDE"], "ATTITUDE still sent after interval -1"
    # 0 restores the default (25 Hz).
    ack = command_ack(conn, mav.MAV_CMD_SET_MESSAGE_INTERVAL, [att, 0])
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    time.sleep(0.3)
    drain(conn)
    r = rate_on_vehicle_clock(collect(conn, 2.0), "ATTITUDE")
    assert r is not None and abs(r - 25.0) < 1.5
    # A message the vehicle does not stream: FAILED, as ArduPilot answers.
    ack = command_ack(conn, mav.MAV_CMD_SET_MESSAGE_INTERVAL, [mavutil.mavlink.MAVLINK_MSG_ID_RC_CHANNELS, 100000])
    assert ack is not None and ack.result == mav.MAV_RESULT_FAILED


def test_request_data_stream_sets_ardupilot_stream_groups(start_sim):
    port = free_port()
    start_sim("--url", f"udpin:127.0.0.1:{port}", "--start", "immediately")
    conn = gcs_udp(port)
    assert wait_for(conn, "HEARTBEAT", 15) is not None
    conn.mav.request_data_stream_send(1, 1, mav.MAV_DATA_STREAM_EXTRA1, 2, 1)
    conn.mav.request_data_stream_send(1, 1, mav.MAV_DATA_STREAM_POSITION, 0, 0)
    time.sleep(0.5)
    drain(conn)
    msgs = collect(conn, 3.0)
    for name in ["ATTITUDE", "ATTITUDE_QUATERNION"]:
        r = rate_on_vehicle_clock(msgs, name)
        assert r is not None and abs(r - 2.0) < 0.2, f"{name} at {r} Hz after EXTRA1 = 2 Hz"
    types = [m.get_type() for m in msgs]
    assert "GLOBAL_POSITION_INT" not in types and "LOCAL_POSITION_NED" not in types
    assert "HIGHRES_IMU" in types and "HEARTBEAT" in types


def test_gripper_release_is_acked_and_announced(start_sim):
    port = free_port()
    sim = start_sim("--url", f"udpin:127.0.0.1:{port}", "--start", "immediately")
    conn = gcs_udp(port)
    assert wait_for(conn, "HEARTBEAT", 15) is not None
    # Wrong gripper instance or action: DENIED, nothing released.
    ack = command_ack(conn, mav.MAV_CMD_DO_GRIPPER, [2, 0])
    assert ack is not None and ack.result == mav.MAV_RESULT_DENIED
    ack = command_ack(conn, mav.MAV_CMD_DO_GRIPPER, [1, 1])
    assert ack is not None and ack.result == mav.MAV_RESULT_DENIED
    before = wait_for(conn, "SYSTEM_TIME", 3)
    assert before is not None
    ack = command_ack(conn, mav.MAV_CMD_DO_GRIPPER, [1, 0])
    assert ack is not None, "no COMMAND_ACK for MAV_CMD_DO_GRIPPER:\n" + sim.log_text()
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    assert ack.target_system == 255 and ack.target_component == 190
    rel = wait_for(conn, "NAMED_VALUE_INT", 5, lambda m: m.name == "WING_REL")
    assert rel is not None and rel.value == 1
    assert rel.time_boot_ms >= before.time_boot_ms
    # Announced again every second with the same release instant, and a STATUSTEXT NOTICE.
    msgs = collect(conn, 3.5)
    again = [m for m in msgs if m.get_type() == "NAMED_VALUE_INT" and m.name == "WING_REL"]
    assert len(again) >= 2 and all(m.time_boot_ms == rel.time_boot_ms for m in again)
    texts = [m for m in msgs if m.get_type() == "STATUSTEXT"]
    notice = [m for m in texts if "Wing released" in m.text]
    # The STATUSTEXT may have come before the first WING_REL was read; check the log otherwise.
    assert notice or "wing released" in sim.log_text()
    if notice:
        assert notice[0].severity == mav.MAV_SEVERITY_NOTICE
    # A second release: DENIED.
    ack = command_ack(conn, mav.MAV_CMD_DO_GRIPPER, [1, 0])
    assert ack is not None and ack.result == mav.MAV_RESULT_DENIED


def test_every_command_gets_an_ack(start_sim):
    port = free_port()
    start_sim("--url", f"udpin:127.0.0.1:{port}", "--start", "immediately")
    conn = gcs_udp(port)
    assert wait_for(conn, "HEARTBEAT", 15) is not None
    # Known to the dialect but not implemented.
    ack = command_ack(conn, mav.MAV_CMD_DO_SET_SERVO, [5, 1500])
    assert ack is not None and ack.result == mav.MAV_RESULT_UNSUPPORTED
    # Not in the dialect at all: answered from the raw frame.
    ack = command_ack(conn, 45678, [1])
    assert ack is not None and ack.result == mav.MAV_RESULT_UNSUPPORTED
    # Addressed to another system: ignored.
    conn.mav.command_long_send(42, 1, mav.MAV_CMD_DO_SET_SERVO, 0, 0, 0, 0, 0, 0, 0, 0)
    assert wait_for(conn, "COMMAND_ACK", 1.5) is None
    # Arming on the ground is accepted and shows in the heartbeat.
    ack = command_ack(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, [1])
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    hb = wait_for(conn, "HEARTBEAT", 3, lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert hb is not None
    # TIMESYNC is answered.
    conn.mav.timesync_send(0, 123456789)
    ts = wait_for(conn, "TIMESYNC", 3, lambda m: m.tc1 != 0)
    assert ts is not None and ts.ts1 == 123456789


def test_scaled_imu_milli_g_matches_highres_imu(start_sim):
    port = free_port()
    start_sim("--url", f"udpin:127.0.0.1:{port}", "--start", "immediately")
    conn = gcs_udp(port)
    # From rest (the default profile idles 2 s) into the ground run.
    msgs = collect(conn, 4.0)
    hi = {m.time_usec // 1000: m for m in msgs if m.get_type() == "HIGHRES_IMU"}
    sc = {m.time_boot_ms: m for m in msgs if m.get_type() == "SCALED_IMU"}
    pairs = [(sc[t], hi[t]) for t in sc if t in hi]
    assert len(pairs) > 50
    for s, h in pairs:
        for axis in "xyz":
            mg = getattr(s, axis + "acc")
            ms2 = getattr(h, axis + "acc")
            # ArduPilot's scaling: milli-g = a * 1000 / 9.80665, rounded.
            assert abs(mg - ms2 * 1000.0 / G) <= 0.51, (axis, mg, ms2)
        assert abs(s.xgyro - h.xgyro * 1000.0) <= 0.51
    # At rest on the wheels: z = -1 g in FRD.
    rest = [s for s, h in pairs if abs(h.xacc) < 1e-6]
    assert rest and all(s.zacc == -1000 for s in rest)


def test_default_profile_telemetry_from_a_batch_tlog(uav_sim_bin, tmp_path):
    import numpy as np
    from scipy.integrate import cumulative_trapezoid

    tlog = tmp_path / "flight.tlog"
    r = subprocess.run([str(uav_sim_bin), "--batch-tlog", str(tlog)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    # The file is a MAVProxy .tlog: 8-byte big-endian us timestamps before every frame.
    raw = tlog.read_bytes()
    (t_first,) = struct.unpack(">Q", raw[:8])
    assert raw[8] == 0xFD and 1.7e15 < t_first < 2.0e15
    conn = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    hi, gpi, modes, rel, texts, hbs = [], [], [], [], [], []
    while True:
        m = conn.recv_match(blocking=False)
        if m is None:
            break
        t = m.get_type()
        if t == "HIGHRES_IMU":
            hi.append((m.time_usec / 1e6, -m.zacc / G))
        elif t == "GLOBAL_POSITION_INT":
            gpi.append(m)
        elif t == "HEARTBEAT":
            hbs.append(m)
            if not modes or modes[-1] != m.custom_mode:
                modes.append(m.custom_mode)
        elif t == "NAMED_VALUE_INT" and m.name == "WING_REL":
            rel.append(m)
        elif t == "STATUSTEXT":
            texts.append(m.text)
    nz = np.array([v for _, v in hi])
    t_hi = np.array([t for t, _ in hi])
    assert abs(nz.max() - 2.5) <= 0.05 and abs(nz.min() + 1.0) <= 0.05
    # Plateaus of at least 0.5 s at the 50 Hz IMU rate.
    for target in (2.5, -1.0):
        near = np.abs(nz - target) <= 0.05
        best = run = 0
        for k in near:
            run = run + 1 if k else 0
            best = max(best, run)
        assert best / 50.0 >= 0.5, f"plateau at {target} g lasts {best / 50.0} s"
    # The release: announced 6 times (at once, then every second for 5 s) with its instant.
    assert len(rel) == 6 and len({m.time_boot_ms for m in rel}) == 1
    t_rel = rel[0].time_boot_ms / 1000.0
    window = np.abs(nz[(t_hi >= t_rel - 0.4) & (t_hi <= t_rel + 1.0)])
    assert window.size > 60 and window.max() < 0.2, "the wing must be released unloaded"
    assert "Wing released" in texts and "Flight test complete" in texts
    # ArduPlane modes: MANUAL on the ground, TAKEOFF, AUTO, FBWA for the overload, AUTO to land.
    assert modes[:3] == [0, 13, 10] and 5 in modes and modes[-1] == 10
    assert hbs[-1].base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED == 0
    assert any(h.system_status == mav.MAV_STATE_ACTIVE for h in hbs)
    # Frames: integrating GLOBAL_POSITION_INT's NED velocity (scipy) reproduces its position.
    t = np.array([m.time_boot_ms / 1000.0 for m in gpi])
    vn = np.array([m.vx / 100.0 for m in gpi])
    ve = np.array([m.vy / 100.0 for m in gpi])
    vd = np.array([m.vz / 100.0 for m in gpi])
    lat0, lon0 = gpi[0].lat * 1e-7, gpi[0].lon * 1e-7
    north = (np.array([m.lat for m in gpi]) * 1e-7 - lat0) * math.radians(1) * 6_356_752.0 / (1 - 0.00669438 * math.sin(math.radians(lat0)) ** 2) ** 1.5
    east = (np.array([m.lon for m in gpi]) * 1e-7 - lon0) * math.radians(1) * 6_378_137.0 / math.sqrt(1 - 0.00669438 * math.sin(math.radians(lat0)) ** 2) * math.cos(math.radians(lat0))
    up = np.array([m.relative_alt / 1000.0 for m in gpi])
    n_int = cumulative_trapezoid(vn, t, initial=0)
    e_int = cumulative_trapezoid(ve, t, initial=0)
    u_int = -cumulative_trapezoid(vd, t, initial=0)
    assert np.abs(east).max() > 300 and np.abs(north).max() > 100, "the flight must go somewhere"
    assert np.abs(n_int - north).max() < 5.0
    assert np.abs(e_int - east).max() < 5.0
    assert np.abs(u_int - up).max() < 2.0


def test_waits_for_a_ground_station_then_flies(start_sim):
    port = free_port()
    start_sim("--url", f"udpin:127.0.0.1:{port}", "--speedup", "5")
    conn = gcs_udp(port)
    # Our first heartbeat registers us as a peer and starts the flight.
    st = wait_for(conn, "STATUSTEXT", 15, lambda m: "Flight test started" in m.text)
    assert st is not None
    armed = wait_for(conn, "HEARTBEAT", 10, lambda m: m.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
    assert armed is not None


def test_sits_on_the_runway_without_a_ground_station(start_sim):
    port = free_port()
    # udpout: the vehicle sends to us, but we never send anything back.
    listener = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="ardupilotmega")
    start_sim("--url", f"udpout:127.0.0.1:{port}", "--speedup", "10")
    msgs = collect(listener, 3.0, keep_alive=False)
    hbs = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert len(hbs) >= 10, "udpout must stream without being asked"
    assert all(h.custom_mode == 0 and h.system_status == mav.MAV_STATE_STANDBY for h in hbs)
    assert all(not h.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED for h in hbs)


def test_exit_after_landing_exits_zero(start_sim):
    port = free_port()
    listener = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", dialect="ardupilotmega")
    sim = start_sim(
        "--url", f"udpout:127.0.0.1:{port}", "--start", "immediately", "--speedup", "40",
        "--exit-after-landing", "--linger", "1",
    )
    texts = []
    end = time.monotonic() + 30
    while sim.proc.poll() is None and time.monotonic() < end:
        m = listener.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
        if m is not None:
            texts.append(m.text)
    assert sim.proc.poll() == 0, "uav-sim did not exit 0 after the landing:\n" + sim.log_text()
    assert "Flight test complete" in texts


def test_sigterm_stops_cleanly(start_sim):
    port = free_port()
    sim = start_sim("--url", f"udpin:127.0.0.1:{port}")
    time.sleep(1.0)
    assert sim.proc.poll() is None
    sim.proc.send_signal(signal.SIGTERM)
    assert sim.proc.wait(timeout=10) == 0
    assert "SIGTERM" in sim.log_text()


def test_bad_arguments_fail_with_a_clear_message(uav_sim_bin, tmp_path):
    r = subprocess.run([str(uav_sim_bin), "--url", "udpin:localhost"], capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "udpin:localhost" in r.stderr and "PORT" in r.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("steps:\n  - arm\n  - takeoff: { heading_deg: 90, rotate_speed: 14 }\n  - land: {}\n")
    r = subprocess.run([str(uav_sim_bin), "--url", "udpin:127.0.0.1:1", "--profile", str(bad)],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode != 0
    assert f"{bad}:3:" in r.stderr and "rotate_speed" in r.stderr, r.stderr
    r = subprocess.run([str(uav_sim_bin), "--url", "udpin:127.0.0.1:1", "--rate", "NOPE=3"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "NOPE" in r.stderr


def test_accelerometer_and_attitude_integrate_to_the_reported_velocity(uav_sim_bin, tmp_path):
    """Strapdown check with scipy: rotating HIGHRES_IMU's specific force (FRD) into NED with
    ATTITUDE_QUATERNION and adding gravity must give the velocity change LOCAL_POSITION_NED
    reports, over every 1 s window of the flight. Catches any sign or frame error in the IMU,
    attitude or velocity outputs."""
    import numpy as np
    from scipy.integrate import trapezoid
    from scipy.spatial.transform import Rotation, Slerp

    tlog = tmp_path / "flight.tlog"
    r = subprocess.run([str(uav_sim_bin), "--batch-tlog", str(tlog), "--profile", "default"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    conn = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
    imu, att, vel = [], [], []
    while True:
        m = conn.recv_match(blocking=False)
        if m is None:
            break
        t = m.get_type()
        if t == "HIGHRES_IMU":
            imu.append((m.time_usec / 1e6, m.xacc, m.yacc, m.zacc))
        elif t == "ATTITUDE_QUATERNION":
            att.append((m.time_boot_ms / 1000.0, m.q2, m.q3, m.q4, m.q1))
        elif t == "LOCAL_POSITION_NED":
            vel.append((m.time_boot_ms / 1000.0, m.vx, m.vy, m.vz))
    imu, att, vel = np.array(imu), np.array(att), np.array(vel)
    slerp = Slerp(att[:, 0], Rotation.from_quat(att[:, 1:5]))
    inside = (imu[:, 0] >= att[0, 0]) & (imu[:, 0] <= att[-1, 0])
    ti = imu[inside, 0]
    a_ned = slerp(ti).apply(imu[inside, 1:4]) + np.array([0.0, 0.0, G])
    windows = 0
    worst = 0.0
    for k in range(len(vel) - 10):
        t0, t1 = vel[k, 0], vel[k + 10, 0]
        sel = (ti >= t0 - 1e-9) & (ti <= t1 + 1e-9)
        if sel.sum() < 45:
            continue
        dv_pred = trapezoid(a_ned[sel], ti[sel], axis=0)
        dv_meas = vel[k + 10, 1:4] - vel[k, 1:4]
        worst = max(worst, float(np.abs(dv_pred - dv_meas).max()))
        windows += 1
    assert windows > 1000
    # The attitude stream is 25 Hz (interpolated), the IMU 50 Hz: a few cm/s per second.
    assert worst < 0.1, f"strapdown velocity mismatch up to {worst:.3f} m/s in a 1 s window"


def test_commanded_release_waits_in_loiter_then_releases_unloaded(start_sim):
    port = free_port()
    sim = start_sim("--url", f"udpin:127.0.0.1:{port}", "--profile", "commanded", "--speedup", "8")
    conn = gcs_udp(port)
    # The release step holds a LOITER orbit (ArduPlane mode 12) until the command.
    hb = wait_for(conn, "HEARTBEAT", 40, lambda m: m.custom_mode == 12)
    assert hb is not None, "never reached the release hold:\n" + sim.log_text()
    assert hb.system_status == mav.MAV_STATE_ACTIVE and hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    # Still stowed while holding: no WING_REL.
    msgs = collect(conn, 1.0)
    assert not [m for m in msgs if m.get_type() == "NAMED_VALUE_INT"]
    ack = command_ack(conn, mav.MAV_CMD_DO_GRIPPER, [1, 0])
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    nz = []
    rel = None
    end = time.monotonic() + 10
    while time.monotonic() < end and (rel is None or nz[-1][0] < rel + 1.2):
        m = conn.recv_match(blocking=True, timeout=0.2)
        if m is None:
            continue
        if m.get_type() == "HIGHRES_IMU":
            nz.append((m.time_usec / 1e6, -m.zacc / G))
        elif m.get_type() == "NAMED_VALUE_INT" and m.name == "WING_REL" and rel is None:
            rel = m.time_boot_ms / 1000.0
    assert rel is not None, "no WING_REL after the release command:\n" + sim.log_text()
    around = [v for t, v in nz if rel - 0.4 <= t <= rel + 1.0]
    assert len(around) > 40 and max(abs(v) for v in around) < 0.2, "released with the wing loaded"


def test_serial_link_on_a_pseudo_terminal(start_sim):
    import pty
    import tty

    master, slave = pty.openpty()
    tty.setraw(master)
    path = os.ttyname(slave)
    sim = start_sim("--url", f"serial:{path}:115200", "--start", "immediately", "--rate", "HIGHRES_IMU=5",
                    "--rate", "SCALED_IMU=5", "--rate", "ATTITUDE_QUATERNION=0")
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    got = []
    end = time.monotonic() + 15
    os.set_blocking(master, False)
    while time.monotonic() < end and not any(m.get_type() == "HEARTBEAT" for m in got):
        try:
            data = os.read(master, 4096)
        except BlockingIOError:
            time.sleep(0.05)
            continue
        got.extend(m for m in (parser.parse_buffer(data) or []) if m.get_type() != "BAD_DATA")
    hbs = [m for m in got if m.get_type() == "HEARTBEAT"]
    assert hbs and hbs[0].type == mav.MAV_TYPE_FIXED_WING, "no HEARTBEAT on the serial port:\n" + sim.log_text()
    # A command over the serial link is answered on it.
    gcs = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    frame = gcs.command_long_encode(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
    os.write(master, frame.pack(gcs))
    ack = None
    end = time.monotonic() + 10
    while time.monotonic() < end and ack is None:
        try:
            data = os.read(master, 4096)
        except BlockingIOError:
            time.sleep(0.05)
            continue
        for m in parser.parse_buffer(data) or []:
            if m.get_type() == "COMMAND_ACK":
                ack = m
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    os.close(master)
    os.close(slave)


def test_default_profile_through_the_bridge_converter_reaches_the_load_factors(uav_sim_bin, tmp_path):
    """The default flight's telemetry through the bridge's own conversion (morphwing_mavlink's
    LinkProcessor, offline over the .tlog): n_z = linear_acceleration.z (FLU) / g of /uav/imu/data
    reaches +2.5 g and -1 g within 0.05 g, and the release becomes one /wing/release."""
    import json

    from conftest import built

    tool = built("morphwing_mavlink", example="mavlink_tool")
    tlog = tmp_path / "flight.tlog"
    r = subprocess.run([str(uav_sim_bin), "--batch-tlog", str(tlog)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(tool), "tlog-convert", str(tlog), "--print", "imu/data"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    nz, summary = [], None
    for line in r.stdout.splitlines():
        d = json.loads(line)
        if "topic" in d:
            nz.append(d["msg"]["linear_acceleration"]["z"] / G)
        elif "per_topic" in d:
            summary = d
    assert summary is not None and len(nz) > 1000
    assert abs(max(nz) - 2.5) <= 0.05 and abs(min(nz) + 1.0) <= 0.05, (max(nz), min(nz))
    assert summary["per_topic"].get("/wing/release") == 1


def test_default_flight_live_through_the_bridge_core(uav_sim_bin):
    """uav-sim (udpin) and the bridge core (`mavlink_tool bridge`, udpout) live on localhost at
    10x speed: the bridge's heartbeat starts the flight, its stream requests are honoured, and
    the load factor of its /uav/imu/data reaches +2.5 g and -1 g within 0.05 g; the release
    becomes one /wing/release; the vehicle exits 0 after the landing."""
    import json

    from conftest import built

    tool = built("morphwing_mavlink", example="mavlink_tool")
    port = free_port()
    sim = Sim(uav_sim_bin, "--url", f"udpin:127.0.0.1:{port}", "--speedup", "10", "--exit-after-landing",
              "--linger", "1")
    try:
        r = subprocess.run(
            [str(tool), "bridge", "--url", f"udpout:127.0.0.1:{port}", "--duration", "20",
             "--topics", "imu/data,/wing/release"],
            capture_output=True, text=True, timeout=120,
        )
        assert r.returncode == 0, r.stderr[-3000:]
        assert sim.proc.wait(timeout=30) == 0, sim.log_text()
    finally:
        sim.stop()
    nz, releases = [], 0
    for line in r.stdout.splitlines():
        d = json.loads(line)
        if d.get("topic", "").endswith("imu/data"):
            nz.append(d["msg"]["linear_acceleration"]["z"] / G)
        elif d.get("topic") == "/wing/release":
            releases += 1
    assert len(nz) > 2000, f"only {len(nz)} /uav/imu/data messages"
    assert abs(max(nz) - 2.5) <= 0.05 and abs(min(nz) + 1.0) <= 0.05, (max(nz), min(nz))
    assert releases == 1
    assert "SET_MESSAGE_INTERVAL" in sim.log_text()


# --- the link on morphwing_mavlink: fan-out forms, junk, signing ------------------------------


ANSI = __import__("re").compile(r"\x1b\[[0-9;]*m")


def stop_counts(sim):
    """SIGTERM, then the counters of the vehicle's `uav-sim stopped` log line."""
    import re

    sim.proc.send_signal(signal.SIGTERM)
    assert sim.proc.wait(timeout=10) == 0, sim.log_text()
    line = [ln for ln in ANSI.sub("", sim.log_text()).splitlines() if "uav-sim stopped" in ln]
    assert line, "no `uav-sim stopped` line:\n" + sim.log_text()
    return {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)\b", line[-1])}


def junk_stream(mavobj):
    """Noise, a HEARTBEAT with a broken checksum, a frame cut short by the next one, and bytes
    that only look like a start of frame; ends with a valid HEARTBEAT."""
    hb = lambda: bytearray(  # noqa: E731
        mavobj.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(mavobj)
    )
    bad = hb()
    bad[-1] ^= 0x5A
    cut = hb()[:9]
    return b"\x00\x01line noise\xfd\x13" + bytes(bad) + b"junk" + bytes(cut) + bytes(hb())


def test_junk_over_udp_and_tcp_is_counted_and_the_vehicle_keeps_answering(start_sim):
    port = free_port()
    sim = start_sim("--url", f"udpin:127.0.0.1:{port}", "--start", "immediately")
    conn = gcs_udp(port)
    assert wait_for(conn, "HEARTBEAT", 15) is not None
    for _ in range(3):
        conn.write(junk_stream(conn.mav))
    ack = command_ack(conn, mav.MAV_CMD_REQUEST_MESSAGE, [mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION])
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED
    c = stop_counts(sim)
    assert c["crc_errors"] == 3, c
    assert c["parse_errors"] >= 6, c
    assert c["received"] >= 4, c

    port = free_port(socket.SOCK_STREAM)
    sim = start_sim("--url", f"tcpin:127.0.0.1:{port}", "--start", "immediately")
    s = None
    end = time.monotonic() + 20
    while s is None and time.monotonic() < end:
        try:
            s = socket.create_connection(("127.0.0.1", port), timeout=1)
        except OSError:
            time.sleep(0.2)
    assert s is not None, sim.log_text()
    gcs = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    # The stream in 7-byte pieces: frames and junk split anywhere.
    data = junk_stream(gcs) + gcs.command_long_encode(
        1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
    ).pack(gcs)
    for k in range(0, len(data), 7):
        s.sendall(data[k : k + 7])
        time.sleep(0.002)
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    ack = None
    end = time.monotonic() + 10
    s.settimeout(0.2)
    while ack is None and time.monotonic() < end:
        try:
            chunk = s.recv(65536)
        except socket.timeout:
            continue
        for m in parser.parse_buffer(chunk) or []:
            if m.get_type() == "COMMAND_ACK" and m.command == mav.MAV_CMD_REQUEST_MESSAGE:
                ack = m
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, sim.log_text()
    s.close()
    c = stop_counts(sim)
    assert c["crc_errors"] == 1 and c["parse_errors"] >= 2 and c["received"] == 2, c


def test_tcpin_serves_two_clients_at_once(start_sim):
    port = free_port(socket.SOCK_STREAM)
    sim = start_sim("--url", f"tcpin:127.0.0.1:{port}", "--start", "immediately")
    conns = []
    end = time.monotonic() + 20
    while len(conns) < 2 and time.monotonic() < end:
        try:
            conns.append(mavutil.mavlink_connection(
                f"tcp:127.0.0.1:{port}", source_system=255 - len(conns), source_component=190,
                dialect="ardupilotmega", retries=0,
            ))
        except Exception:
            time.sleep(0.2)
    assert len(conns) == 2, sim.log_text()
    a, b = conns
    assert wait_for(a, "HEARTBEAT", 10) is not None and wait_for(b, "HEARTBEAT", 10) is not None
    # The second connection does not take the stream away from the first.
    time.sleep(1.0)
    drain(a)
    drain(b)
    assert len([m for m in collect(a, 2.0) if m.get_type() == "ATTITUDE"]) >= 30
    assert len([m for m in collect(b, 2.0) if m.get_type() == "ATTITUDE"]) >= 30
    # Each one's command is answered (answers go to every client; each finds its own).
    cmd = mav.MAV_CMD_REQUEST_MESSAGE
    for conn, sysid in ((a, 255), (b, 254)):
        conn.mav.command_long_send(1, 1, cmd, 0, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0)
        ack = wait_for(conn, "COMMAND_ACK", 5, lambda m: m.command == cmd and m.target_system == sysid)
        assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED


def test_udpin_streams_to_every_ground_station(start_sim):
    port = free_port()
    start_sim("--url", f"udpin:127.0.0.1:{port}", "--start", "immediately")
    a = gcs_udp(port)
    b = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=254, source_component=190, dialect="ardupilotmega"
    )
    assert wait_for(a, "HEARTBEAT", 15) is not None and wait_for(b, "HEARTBEAT", 15) is not None
    # Both keep sending heartbeats; both keep getting the 50 Hz IMU.
    end = time.monotonic() + 2.5
    got = {id(a): 0, id(b): 0}
    next_hb = 0.0
    while time.monotonic() < end:
        if time.monotonic() >= next_hb:
            hello(a)
            hello(b)
            next_hb = time.monotonic() + 1.0
        for c in (a, b):
            m = c.recv_match(type="HIGHRES_IMU", blocking=True, timeout=0.01)
            got[id(c)] += m is not None
    assert got[id(a)] >= 50 and got[id(b)] >= 50, got


def test_udpbcast_broadcasts_and_hears_the_answer(start_sim):
    port = free_port()
    listener = mavutil.mavlink_connection(f"udpin:0.0.0.0:{port}", source_system=255, source_component=190,
                                          dialect="ardupilotmega")
    # 127.255.255.255: the loopback network's broadcast address (needs SO_BROADCAST).
    sim = start_sim("--url", f"udpbcast:127.255.255.255:{port}", "--start", "immediately")
    hb = wait_for(listener, "HEARTBEAT", 15, keep_alive=False)
    assert hb is not None and hb.type == mav.MAV_TYPE_FIXED_WING, sim.log_text()
    # pymavlink's udpin answers the address it heard from: the vehicle's socket.
    ack = command_ack(listener, mav.MAV_CMD_DO_GRIPPER, [2, 0])
    assert ack is not None and ack.result == mav.MAV_RESULT_DENIED


def write_key(tmp_path, name, passphrase):
    """A MAVProxy-style passphrase key file and its 32-byte key (SHA-256 of the passphrase)."""
    import hashlib

    path = tmp_path / name
    path.write_text(passphrase + "\n")
    return path, hashlib.sha256(passphrase.encode("ascii")).digest()


def test_signing_against_pymavlink(start_sim, tmp_path):
    keyfile, key = write_key(tmp_path, "key.txt", "morphwing flight test")
    port = free_port()
    sim = start_sim("--url", f"udpin:127.0.0.1:{port}", "--signing-key", str(keyfile), "--rate", "HIGHRES_IMU=5")
    # An unsigned ground station: the vehicle's frames reach it, signed, but nothing it sends is
    # accepted: no answer to its command, and its heartbeat does not start the flight.
    plain = gcs_udp(port)
    hb = wait_for(plain, "HEARTBEAT", 15)
    assert hb is not None, sim.log_text()
    assert hb.get_msgbuf()[2] & 0x01, "the vehicle's frames must be signed"
    plain.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                                0, 0, 0, 0, 0, 0)
    assert wait_for(plain, "COMMAND_ACK", 2.0) is None
    hbs = [m for m in collect(plain, 1.5) if m.get_type() == "HEARTBEAT"]
    assert hbs and all(h.custom_mode == 0 and not h.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED for h in hbs)
    # A ground station with the wrong key: pymavlink rejects every vehicle frame.
    wrong = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=250, source_component=190,
                                       dialect="ardupilotmega")
    wrong.setup_signing(__import__("hashlib").sha256(b"not the key").digest(), sign_outgoing=True)
    assert wait_for(wrong, "HEARTBEAT", 3.0) is None
    assert wrong.mav.signing.badsig_count > 0 and wrong.mav.signing.goodsig_count == 0
    # With the key: every frame verifies, commands are answered, the heartbeat starts the flight.
    good = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190,
                                      dialect="ardupilotmega")
    good.setup_signing(key, sign_outgoing=True)
    ack = command_ack(good, mav.MAV_CMD_REQUEST_MESSAGE, [mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION])
    assert ack is not None and ack.result == mav.MAV_RESULT_ACCEPTED, sim.log_text()
    st = wait_for(good, "STATUSTEXT", 10, lambda m: "Flight test started" in m.text)
    assert st is not None
    collect(good, 1.0)
    assert good.mav.signing.goodsig_count > 20 and good.mav.signing.badsig_count == 0
    c = stop_counts(sim)
    assert c["signature_errors"] >= 3, c


def test_signed_batch_tlog_verifies_with_pymavlink(uav_sim_bin, tmp_path):
    keyfile, key = write_key(tmp_path, "key.txt", "batch key")
    tlog = tmp_path / "signed.tlog"
    r = subprocess.run([str(uav_sim_bin), "--batch-tlog", str(tlog), "--signing-key", str(keyfile),
                        "--profile", "gusts"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    counts = {}
    for k, name in ((key, "right"), (b"\x01" * 32, "wrong")):
        conn = mavutil.mavlink_connection(str(tlog), dialect="ardupilotmega")
        # The batch clock starts on 2026-01-01: accept streams from any time.
        conn.setup_signing(k, sign_outgoing=False, initial_timestamp=0)
        n = 0
        while conn.recv_match(blocking=False) is not None:
            n += 1
        counts[name] = (n, conn.mav.signing.goodsig_count, conn.mav.signing.badsig_count)
    n, good, bad = counts["right"]
    assert n > 10000 and good >= n - 1 and bad == 0, counts
    assert counts["wrong"][1] == 0 and counts["wrong"][2] > 10000, counts
    # A bad key file is an error naming it.
    bad_key = tmp_path / "empty.key"
    bad_key.write_text("")
    r = subprocess.run([str(uav_sim_bin), "--batch-tlog", str(tmp_path / "x.tlog"), "--signing-key", str(bad_key)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and str(bad_key) in r.stderr, r.stderr


def test_tcpout_waits_for_the_server_and_reconnects(start_sim):
    """tcpout is morphwing_mavlink's transport: it keeps trying until the ground station's
    server is up, and comes back after the server goes away and returns."""
    port = free_port(socket.SOCK_STREAM)
    sim = start_sim("--url", f"tcpout:127.0.0.1:{port}", "--start", "immediately")
    time.sleep(1.5)  # the vehicle is already retrying
    for attempt in range(2):
        server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        server.bind(("127.0.0.1", port))
        server.listen(1)
        server.settimeout(10)
        try:
            conn, _ = server.accept()
        except socket.timeout:
            pytest.fail(f"the vehicle did not connect (attempt {attempt}):\n" + sim.log_text())
        parser = mav.MAVLink(None)
        parser.robust_parsing = True
        conn.settimeout(0.2)
        hb = None
        end = time.monotonic() + 5
        while hb is None and time.monotonic() < end:
            try:
                data = conn.recv(65536)
            except socket.timeout:
                continue
            hb = next((m for m in parser.parse_buffer(data) or [] if m.get_type() == "HEARTBEAT"), None)
        assert hb is not None and hb.type == mav.MAV_TYPE_FIXED_WING, sim.log_text()
        conn.close()
        server.close()
    assert sim.proc.poll() is None

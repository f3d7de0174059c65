"""`morphwing monitor` against real peers: the simulated UAV (`morphwing node uav-sim`) over
MAVLink with pymavlink decoding the same stream independently, and rclpy publishing the ROS 2
topics of the bridge / wing / loads nodes with known values (the bridge node itself is not
built yet). The screen is read with `tmux capture-pane`.

Run with `. tests/setup-env.sh && python3 -m pytest tests/monitor -q` (tmux must be installed:
Debian package `tmux`).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import pytest

from conftest import require_env, wait_until

os.environ.setdefault("MAVLINK20", "1")
try:
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as mav
except ImportError as e:  # pragma: no cover - environment problem, reported as such
    raise RuntimeError(
        f"pymavlink is missing ({e}): run the tests after `. tests/setup-env.sh` (tests/requirements.txt)"
    ) from e

G0 = 9.80665
COLS, ROWS = 160, 48


def free_port(kind=socket.SOCK_DGRAM) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


# ----------------------------------------------------------------------------------------------
# tmux


class Tmux:
    """A private tmux server (its own socket) running one command in a COLS x ROWS window."""

    def __init__(self, command: list[str], env: dict[str, str] | None = None):
        if shutil.which("tmux") is None:
            pytest.fail("tmux is not installed (Debian package `tmux`): the screen tests need it")
        self.sock = f"mwmon-{os.getpid()}-{id(self)}"
        self.exit_file = Path(tempfile.mkstemp(prefix="monitor_exit_")[1])
        self.exit_file.write_text("")
        full_env = dict(os.environ)
        full_env.update(env or {})
        full_env.setdefault("LANG", "C.UTF-8")
        full_env["TERM"] = "xterm-256color"
        # The exit status goes to a file: the pane closes when the command ends.
        shell = " ".join(_sh_quote(c) for c in command) + f"; echo $? > {_sh_quote(str(self.exit_file))}"
        subprocess.run(
            ["tmux", "-u", "-L", self.sock, "-f", "/dev/null", "new-session", "-d", "-s", "mon",
             "-x", str(COLS), "-y", str(ROWS), "sh", "-c", shell],
            check=True, env=full_env,
        )

    def capture(self, joined: bool = False) -> str:
        """The pane's text; `joined`: lines wrapped by the terminal joined back (-J)."""
        extra = ["-J"] if joined else []
        r = subprocess.run(["tmux", "-u", "-L", self.sock, "capture-pane", "-p", *extra, "-t", "mon"],
                           capture_output=True, text=True)
        return r.stdout if r.returncode == 0 else ""

    def keys(self, *keys: str):
        subprocess.run(["tmux", "-L", self.sock, "send-keys", "-t", "mon", *keys], check=True)

    def exit_status(self):
        t = self.exit_file.read_text().strip()
        return int(t) if t else None

    def close(self):
        subprocess.run(["tmux", "-L", self.sock, "kill-server"], capture_output=True)


def _sh_quote(s: str) -> str:
    return "'" + s.replace("'", "'\\''") + "'"


@pytest.fixture
def tmux():
    made = []

    def start(command, env=None):
        t = Tmux(command, env)
        made.append(t)
        return t

    yield start
    for t in made:
        t.close()


# ----------------------------------------------------------------------------------------------
# processes


class Proc:
    """A child process with its output in a temporary file."""

    def __init__(self, args, stdout=None):
        self.log = tempfile.NamedTemporaryFile(prefix="monitor_test_", suffix=".log", delete=False)
        self.proc = subprocess.Popen([str(a) for a in args], stdout=stdout or self.log, stderr=self.log,
                                     text=True)

    def log_text(self) -> str:
        self.log.flush()
        return Path(self.log.name).read_text(errors="replace")

    def stop(self, sig=signal.SIGTERM, timeout=15):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


@pytest.fixture
def procs():
    ps = []

    def start(args, stdout=None):
        p = Proc(args, stdout)
        ps.append(p)
        return p

    yield start
    for p in ps:
        p.stop()


# ----------------------------------------------------------------------------------------------
# pymavlink: the independent decoder of the same stream


class Listener:
    """pymavlink as a second ground station on the vehicle's link, recording every message with
    its wall-clock receive time, in a thread (a GCS HEARTBEAT each second keeps the vehicle
    answering)."""

    KEEP = {"HEARTBEAT", "VFR_HUD", "ATTITUDE", "HIGHRES_IMU", "NAMED_VALUE_INT", "GLOBAL_POSITION_INT"}

    def __init__(self, url: str):
        end = time.monotonic() + 20
        self.conn = None
        while self.conn is None:
            try:
                self.conn = mavutil.mavlink_connection(url, source_system=254, source_component=190,
                                                       dialect="ardupilotmega", retries=0)
            except Exception:
                if time.monotonic() > end:
                    raise
                time.sleep(0.2)
        self.msgs: list[tuple[float, object]] = []
        self.lock = threading.Lock()
        self.stop_flag = False
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        next_hb = 0.0
        while not self.stop_flag:
            if time.monotonic() >= next_hb:
                try:
                    self.conn.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                except OSError:
                    pass
                next_hb = time.monotonic() + 1.0
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.05)
            except Exception:
                continue
            if m is None or m.get_type() not in self.KEEP or m.get_srcSystem() != 1:
                continue
            with self.lock:
                self.msgs.append((time.time(), m))

    def of(self, mtype: str, since: float = 0.0, until: float = math.inf):
        with self.lock:
            return [(t, m) for t, m in self.msgs if m.get_type() == mtype and since <= t <= until]

    def close(self):
        self.stop_flag = True
        self.thread.join(timeout=2)
        self.conn.close()


@pytest.fixture
def listener():
    made = []

    def start(url):
        lst = Listener(url)
        made.append(lst)
        return lst

    yield start
    for lst in made:
        lst.close()


# ----------------------------------------------------------------------------------------------
# screen parsing


def field(screen: str, pattern: str):
    m = re.search(pattern, screen)
    return m.group(1) if m else None


def screen_values(screen: str) -> dict:
    v = {
        "mode": field(screen, r"mode (\S+)"),
        "airspeed": field(screen, r"airspeed\s+(-?\d+\.\d) m/s"),
        "groundspeed": field(screen, r"groundspeed\s+(-?\d+\.\d) m/s"),
        "altitude": field(screen, r"altitude\s+(-?\d+\.\d) m AMSL"),
        "roll": field(screen, r"roll\s+([+-]\d+\.\d)°"),
        "pitch": field(screen, r"pitch\s+([+-]\d+\.\d)°"),
        "heading": field(screen, r"heading\s+(\d+\.\d)°"),
        "nz": field(screen, r"n_z ([+-]\d+\.\d\d) g"),
        "frames": field(screen, r"frames (\d+)"),
    }
    for k in ("airspeed", "groundspeed", "altitude", "roll", "pitch", "heading", "nz"):
        if v[k] is not None:
            v[k] = float(v[k])
    return v


def angle_diff_deg(a, b):
    d = (a - b) % 360.0
    return min(d, 360.0 - d)


def mode_name(hb) -> str:
    return mavutil.mode_string_v10(hb)


# ----------------------------------------------------------------------------------------------
# MAVLink: the screen against pymavlink


def test_screen_shows_what_the_vehicle_sends(morphwing_bin, procs, listener, tmux):
    """uav-sim on udpin, the monitor (`--url udpout:`) in tmux and pymavlink on the same port:
    every capture of the screen shows a mode, airspeed, altitude and attitude that pymavlink
    decoded from the vehicle within the last second, rounded as displayed; the message rates in
    the link panel match the rates pymavlink measures (the monitor's stream requests took
    effect); the lock states say n/a."""
    port = free_port()
    sim = procs([morphwing_bin, "node", "uav-sim", "--url", f"udpin:127.0.0.1:{port}", "--seed", "3"])
    lst = listener(f"udpout:127.0.0.1:{port}")
    t = tmux([str(morphwing_bin), "monitor", "--url", f"udpout:127.0.0.1:{port}"])
    wait_until(lambda: lst.of("HEARTBEAT"), 30, "pymavlink to hear the vehicle:\n" + sim.log_text())
    screen = wait_until(lambda: (lambda s: s if "CONNECTED" in s and "m AMSL" in s and "roll" in s else None)(t.capture()),
                        30, "the monitor screen to show a connected vehicle")
    assert "n/a (MAVLink only)" in screen, screen
    assert f"MAVLink udpout:127.0.0.1:{port}" in screen

    checked = 0
    modes = set()
    deadline = time.monotonic() + 25
    while time.monotonic() < deadline and checked < 12:
        time.sleep(1.0)
        t_cap = time.time()
        screen = t.capture()
        v = screen_values(screen)
        if None in (v["mode"], v["airspeed"], v["altitude"], v["roll"], v["pitch"], v["heading"]):
            continue
        window = (t_cap - 1.5, t_cap + 0.2)
        huds = [m for _, m in lst.of("VFR_HUD", *window)]
        atts = [m for _, m in lst.of("ATTITUDE", *window)]
        hbs = [m for _, m in lst.of("HEARTBEAT", t_cap - 3.0, t_cap + 0.2)]
        assert huds and atts and hbs, "pymavlink received nothing around the capture"
        # Display rounding: one decimal (+ float32 of the MAVLink fields).
        assert any(abs(round(h.airspeed, 1) - v["airspeed"]) < 0.051 for h in huds), (v, [h.airspeed for h in huds])
        assert any(abs(round(h.alt, 1) - v["altitude"]) < 0.051 for h in huds), (v, [h.alt for h in huds])
        assert any(abs(round(h.groundspeed, 1) - v["groundspeed"]) < 0.051 for h in huds), v
        # Attitude: the screen's comes from ATTITUDE_QUATERNION through the ENU/FLU quaternion;
        # pymavlink's ATTITUDE is the same attitude as Euler angles (aircraft convention).
        assert any(abs(math.degrees(a.roll) - v["roll"]) < 0.2 for a in atts), (v, [math.degrees(a.roll) for a in atts])
        assert any(abs(math.degrees(a.pitch) - v["pitch"]) < 0.2 for a in atts), (v, [math.degrees(a.pitch) for a in atts])
        assert any(angle_diff_deg(math.degrees(a.yaw) % 360.0, v["heading"]) < 0.2 for a in atts), v
        assert v["mode"] in {mode_name(h) for h in hbs}, (v["mode"], {mode_name(h) for h in hbs})
        modes.add(v["mode"])
        checked += 1
    assert checked >= 8, f"only {checked} captures had every value:\n{t.capture()}"
    # The vehicle took off during the captures: more than the one mode on the runway.
    assert len(modes) >= 2, modes

    # Message rates: the monitor asked for ATTITUDE and HIGHRES_IMU at 50 Hz (the vehicle's
    # default is 25 Hz for ATTITUDE); pymavlink sees the same stream.
    screen = t.capture()
    shown = {name: float(r) for name, r in re.findall(r"\b(ATTITUDE|HIGHRES_IMU|VFR_HUD) (\d+\.\d)", screen)}
    now = time.time()
    for name in ("ATTITUDE", "VFR_HUD"):
        assert name in shown, f"{name} rate not on the screen:\n{screen}"
        got = lst.of(name, now - 5.0, now)
        measured = len(got) / 5.0
        assert abs(shown[name] - measured) <= 0.15 * measured + 1.0, (name, shown[name], measured)
    assert shown["ATTITUDE"] > 40.0, f"the 50 Hz ATTITUDE request did not take effect: {shown}"
    assert re.search(r"lost 0 \(0\.00 %\)", screen), screen

    # q quits with status 0.
    t.keys("q")
    wait_until(lambda: t.exit_status() is not None, 10, "the monitor to exit after q")
    assert t.exit_status() == 0


def parse_line(line: str) -> dict:
    return dict(kv.split("=", 1) for kv in line.split())


def iso_to_unix(s: str) -> float:
    from datetime import datetime

    return datetime.strptime(s, "%Y-%m-%dT%H:%M:%S.%fZ").replace(tzinfo=__import__("datetime").timezone.utc).timestamp()


def test_plain_lines_follow_the_whole_flight(morphwing_bin, procs, listener):
    """No terminal (stdout is a file): one key=value line per second. Over TCP, the whole
    default flight at 10x (take-off, release in the push-over, +2.5 g and -1 g): each line's
    airspeed, altitude and mode are values pymavlink decoded around the line's time; after the
    release the wing is RELEASED with the time since the release on the vehicle clock; the
    monitor's own load-factor peaks (LoadMonitor, paper limits) match the peaks of the
    HIGHRES_IMU samples pymavlink decoded; SIGTERM exits 0."""
    port = free_port(socket.SOCK_STREAM)
    sim = procs([morphwing_bin, "node", "uav-sim", "--url", f"tcpin:127.0.0.1:{port}", "--speedup", "10",
                 "--exit-after-landing", "--linger", "20"])
    out = tempfile.NamedTemporaryFile(prefix="monitor_plain_", suffix=".txt", delete=False, mode="w+")
    mon = procs([morphwing_bin, "monitor", "--url", f"tcpout:127.0.0.1:{port}"], stdout=out)
    lst = listener(f"tcp:127.0.0.1:{port}")

    def lines():
        return [parse_line(x) for x in Path(out.name).read_text().splitlines() if x.startswith("time=")]

    # The flight: about 130 s of simulated time, 13 s at 10x; the sim exits after landing.
    wait_until(lambda: sim.proc.poll() is not None, 120, "the simulated flight to end:\n" + sim.log_text())
    t_end = time.time()
    assert sim.proc.returncode == 0, sim.log_text()
    time.sleep(1.5)
    code = mon.stop(signal.SIGTERM)
    assert code == 0, mon.log_text()
    ls = lines()
    assert len(ls) >= 12, (len(ls), mon.log_text())
    times = [iso_to_unix(x["time"]) for x in ls]
    gaps = [b - a for a, b in zip(times, times[1:])]
    assert all(0.7 < g < 1.6 for g in gaps), gaps
    expected = ["time", "src", "connected", "link", "hb_age_s", "mode", "armed", "roll_deg", "pitch_deg",
                "hdg_deg", "airspeed_mps", "groundspeed_mps", "alt_m", "rel_alt_m", "climb_mps", "nz_g",
                "nz_status", "nz_src", "nz_peak_pos_g", "nz_peak_neg_g", "wing", "t_rel_s", "locked",
                "loss_pct", "frames", "events"]
    assert list(ls[-1].keys()) == expected

    # Lines while the vehicle was sending (after the sim exits the last values stay on).
    connected = [(t, x) for t, x in zip(times, ls)
                 if x["connected"] == "true" and x["airspeed_mps"] != "nan" and t < t_end - 0.3]
    assert len(connected) >= 10, ls
    for t, x in connected:
        huds = [m for _, m in lst.of("VFR_HUD", t - 0.6, t + 0.1)]
        hbs = [m for _, m in lst.of("HEARTBEAT", t - 2.5, t + 0.1)]
        assert huds, f"pymavlink got no VFR_HUD around {x['time']}"
        assert any(abs(round(h.airspeed, 2) - float(x["airspeed_mps"])) < 0.0051 for h in huds), (x, [h.airspeed for h in huds])
        assert any(abs(round(h.alt, 2) - float(x["alt_m"])) < 0.0051 for h in huds), x
        assert x["mode"] in {mode_name(h) for h in hbs}, (x["mode"], {mode_name(h) for h in hbs})
        assert x["src"] == f"tcpout:127.0.0.1:{port}"
        assert x["locked"] == "n/a"

    # The release: the first WING_REL pymavlink decoded; lines after it say RELEASED.
    rels = [(t, m) for t, m in lst.of("NAMED_VALUE_INT") if m.name == "WING_REL" and m.value == 1]
    assert rels, "pymavlink saw no WING_REL"
    t_rel, rel = rels[0]
    before = [x for t, x in zip(times, ls) if t < t_rel - 0.2]
    after = [(t, x) for t, x in zip(times, ls) if t > t_rel + 0.5]
    assert before and all(x["wing"] == "none" for x in before), before
    assert after and all(x["wing"] == "RELEASED" for _, x in after), after
    for t, x in after[:3]:
        # Vehicle-clock time since the release: pymavlink's newest ATTITUDE before the line.
        att = [m for ta, m in lst.of("ATTITUDE", t - 0.5, t)]
        if not att:
            continue
        expect = (att[-1].time_boot_ms - rel.time_boot_ms) / 1000.0
        # 10x: 0.5 s of wall time between pymavlink's and the monitor's newest frame is 5 s of
        # vehicle time at most; they are normally within a frame or two (0.2 s).
        assert abs(float(x["t_rel_s"]) - expect) < 1.0, (x["t_rel_s"], expect)

    # Load factor: the monitor evaluates imu/data (ATTITUDE_QUATERNION with the latest
    # HIGHRES_IMU specific force) with the paper's limits.
    nz = [-m.zacc / G0 for _, m in lst.of("HIGHRES_IMU")]
    assert len(nz) > 2000, len(nz)
    last = ls[-1]
    peak_pos, peak_neg = float(last["nz_peak_pos_g"]), float(last["nz_peak_neg_g"])
    assert max(nz) - 0.06 <= peak_pos <= max(nz) + 1e-3, (peak_pos, max(nz))
    assert min(nz) - 1e-3 <= peak_neg <= min(nz) + 0.06, (peak_neg, min(nz))
    assert abs(peak_pos - 2.5) < 0.06 and abs(peak_neg + 1.0) < 0.06, (peak_pos, peak_neg)
    assert {x["nz_status"] for x in ls} <= {"OK", "WARNING", "LIMIT_EXCEEDED", "none"}
    assert last["nz_src"] == "local"
    # At least the two WARNING episodes: +2.5 g beyond 0.9 x 2.5, -1 g beyond 0.9 x -1.
    assert int(last["events"]) >= 2, last
    assert last["loss_pct"] == "0.00", last


# ----------------------------------------------------------------------------------------------
# ROS 2: rclpy publishes the topics with known values


def _quat_enu_flu(roll_deg, pitch_deg, heading_deg):
    """The ENU/FLU quaternion (x, y, z, w) of an aircraft attitude, built with scipy."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    r_ned_frd = Rotation.from_euler("ZYX", [heading_deg, pitch_deg, roll_deg], degrees=True).as_matrix()
    t = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # ENU <-> NED
    f = np.diag([1.0, -1.0, -1.0])  # FLU <-> FRD
    return Rotation.from_matrix(t @ r_ned_frd @ f).as_quat()


def test_ros_mode_shows_the_topics(morphwing_bin, rclpy_node, domain_id, tmux):
    """ROS mode: latched /uav/state and /wing/lock_status published before the monitor starts,
    the other topics streamed; the screen shows mode, attitude (the quaternion made with scipy
    from known angles), air data (remapped with --ros-args -r), link statistics and message
    rates, the wing, the load factor first from the monitor's own evaluation of /uav/imu/data and
    then from /loads/load_factor once it is published, the loads node's events and the status
    text; r resets the peaks."""
    require_env()
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from morphwing_msgs.msg import (Airdata, LinkPeer, LinkStatus, LoadFactor, LockStatus, OverloadEvent,
                                    StatusText, VehicleState, WingDeploymentState)
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64

    node = rclpy_node("monitor_test_pub")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pubs = {
        "state": node.create_publisher(VehicleState, "/uav/state", latched),
        "lock": node.create_publisher(LockStatus, "/wing/lock_status", latched),
        "imu": node.create_publisher(Imu, "/uav/imu/data", 10),
        "air": node.create_publisher(Airdata, "/test/airdata", 10),
        "rel": node.create_publisher(Float64, "/uav/global_position/rel_alt", 10),
        "link": node.create_publisher(LinkStatus, "/uav/link", 10),
        "text": node.create_publisher(StatusText, "/uav/statustext", 10),
        "dep": node.create_publisher(WingDeploymentState, "/wing/deployment_state", 10),
        "lf": node.create_publisher(LoadFactor, "/loads/load_factor", 10),
        "ev": node.create_publisher(OverloadEvent, "/loads/events", 10),
    }
    st = VehicleState(connected=True, armed=True, mode="FBWA", vehicle_type=1, autopilot=3, system_status=4,
                      sysid=1, compid=1)
    pubs["state"].publish(st)
    lock = LockStatus(unit_count=5, locked_count=4, released=True, all_locked=False,
                      lock_state=[1, 1, 1, 2, 1])
    pubs["lock"].publish(lock)

    t = tmux([str(morphwing_bin), "monitor", "--ros-args", "-r", "/uav/airdata:=/test/airdata"],
             env={"ROS_DOMAIN_ID": str(domain_id)})

    q = _quat_enu_flu(12.5, -4.0, 231.0)
    n_z = {"v": 1.8}
    stop = threading.Event()
    lf_on = threading.Event()

    def stream():
        k = 0
        while not stop.is_set():
            imu = Imu()
            imu.header.stamp = node.get_clock().now().to_msg()
            imu.header.frame_id = "base_link"
            imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = map(float, q)
            imu.linear_acceleration.z = n_z["v"] * G0
            pubs["imu"].publish(imu)
            if k % 5 == 0:
                pubs["air"].publish(Airdata(airspeed=17.3, groundspeed=16.1, heading=1.0, climb_rate=0.8,
                                            altitude=1234.5, throttle=0.42))
                pubs["rel"].publish(Float64(data=45.6))
                pubs["dep"].publish(WingDeploymentState(phase=3, time_since_release=3.25, semi_span=1.234,
                                                        span_ratio=1.45, model="coupled"))
                if lf_on.is_set():
                    pubs["lf"].publish(LoadFactor(n_z=2.41, n_z_raw=2.44, limit_positive=2.5, limit_negative=-1.0,
                                                  ultimate_positive=3.75, ultimate_negative=-1.5,
                                                  margin_of_safety=0.037, status=1))
            if k % 20 == 0:
                peer = LinkPeer(sysid=1, compid=1, frames_received=4321, frames_lost=53, loss_fraction=0.0121,
                                receive_rate=187.5, msg_ids=[30, 74, 105], msg_rates=[50.0, 10.0, 49.5])
                pubs["link"].publish(LinkStatus(url="udpin:0.0.0.0:14550", connected=True, heartbeat_age=0.3,
                                                frames_received=4321, frames_lost=53, loss_fraction=0.0121,
                                                crc_errors=7, parse_errors=2, receive_rate=187.5, peers=[peer]))
                pubs["state"].publish(st)
            if k == 10:
                pubs["text"].publish(StatusText(severity=5, text="Wing released"))
            k += 1
            time.sleep(0.05)

    th = threading.Thread(target=stream, daemon=True)
    th.start()
    try:
        # The latched lock status was published once, before the monitor started: a late
        # joiner gets it from the writer's history through a reliable repair round (the
        # writer's next periodic HEARTBEAT, seconds with Fast DDS), so it may come after the
        # streamed topics: wait for it too.
        def ready():
            s = t.capture()
            return s if ("FBWA" in s and "1234.5 m AMSL" in s and "4321" in s and "Wing released" in s
                         and "FAULT" in s and "+1.80 g" in s and "4/5 locked" in s) else None

        screen = wait_until(ready, 40, "the monitor to show the ROS topics")
        v = screen_values(screen)
        assert v["mode"] == "FBWA" and "ARMED" in screen and "CONNECTED" in screen, screen
        assert "FIXED_WING" in screen and "ARDUPILOTMEGA" in screen and "ACTIVE" in screen
        assert v["roll"] == 12.5 and v["pitch"] == -4.0 and v["heading"] == 231.0, v
        assert v["airspeed"] == 17.3 and v["groundspeed"] == 16.1 and v["altitude"] == 1234.5, v
        assert re.search(r"rel\. alt\s+45\.6 m", screen), screen
        assert "lost 53 (1.21 %)" in screen and re.search(r"CRC 7\s+parse 2", screen), screen
        assert "ATTITUDE 50.0" in screen and "HIGHRES_IMU 49.5" in screen and "VFR_HUD 10.0" in screen
        # Wing: the latched lock status from before the monitor started, and the deployment.
        assert "4/5 locked" in screen and "4:F" in screen and "1:L" in screen, screen
        assert "1.234 m" in screen and "3.250 s ago" in screen
        # No loads node yet: the monitor's own evaluation (paper limits): 1.8 g is OK.
        assert "local, limits paper" in screen and "+1.80 g" in screen and " OK " in screen, screen
        # CRITICAL: the wing carries load while a unit failed to lock (an episode is announced
        # once it has lasted the monitor's minimum duration after the lock status arrived).
        wait_until(lambda: "CRITICAL" in t.capture(), 10, "CRITICAL: load carried while a unit failed to lock")

        # The loads node appears: its value, status and events take over.
        lf_on.set()
        wait_until(lambda: pubs["ev"].get_subscription_count() > 0, 20, "the monitor's /loads/events reader")
        pubs["ev"].publish(OverloadEvent(kind=2, description="test", duration=0.42, peak_n_z=2.73, limit=2.5,
                                         wing_locked=True, in_progress=False))
        screen = wait_until(lambda: (lambda s: s if "loads node" in s and "+2.41 g" in s and "+2.73" in s else None)(t.capture()),
                            20, "the loads node's values on the screen")
        assert "WARNING" in screen and "LIMIT_EXCEEDED" in screen, screen
        assert re.search(r"LIMIT_EXCEEDED\s+\+2\.73\s+0\.420\s+\+2\.50", screen), screen
        assert "peak +2.41" in screen, screen

        # r resets the peaks: with the loads node gone and n_z now 1.2 g locally, the peak
        # starts again from the new values.
        lf_on.clear()
        n_z["v"] = 1.2
        wait_until(lambda: "+1.20 g" in t.capture(), 20, "the local value after the loads node stopped")
        t.keys("r")
        wait_until(lambda: "peak +1.20" in t.capture(), 10, "the peaks to reset")
    finally:
        stop.set()
        th.join(timeout=2)
    t.keys("q")
    wait_until(lambda: t.exit_status() is not None, 10, "the monitor to exit after q")
    assert t.exit_status() == 0


def test_ros_mode_plain_in_a_terminal(morphwing_bin, rclpy_node, domain_id, tmux):
    """--plain on a terminal prints status lines instead of the screen; namespaces move with
    --uav-ns; the latched state arrives although it was published before the monitor started."""
    require_env()
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from morphwing_msgs.msg import VehicleState

    node = rclpy_node("monitor_test_plain")
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub = node.create_publisher(VehicleState, "/flight7/state", latched)
    pub.publish(VehicleState(connected=True, mode="LOITER", armed=False))
    t = tmux([str(morphwing_bin), "monitor", "--plain", "--uav-ns", "/flight7", "--duration", "8"],
             env={"ROS_DOMAIN_ID": str(domain_id)})
    screen = wait_until(lambda: (lambda s: s if "mode=LOITER" in s else None)(t.capture(joined=True)), 30,
                        "a status line with the latched mode")
    line = next(x for x in screen.splitlines() if x.startswith("time=") and "mode=LOITER" in x)
    kv = parse_line(line)
    assert kv["src"] == f"ros:{domain_id}" and kv["armed"] == "false" and kv["locked"] == "none", kv
    assert "─" not in screen, "no screen drawing in plain mode"
    wait_until(lambda: t.exit_status() is not None, 20, "the monitor to exit after --duration")
    assert t.exit_status() == 0


def test_bad_arguments_are_named(morphwing_bin, tmp_path):
    """Errors name what was wrong: the address, the limits file with its field, a --rate."""
    r = subprocess.run([str(morphwing_bin), "monitor", "--url", "udpin:nowhere", "--plain"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "udpin:nowhere" in r.stderr and "PORT" in r.stderr, r.stderr
    bad = tmp_path / "limits.yaml"
    bad.write_text("load_factor:\n  limit_positive_g: fast\n")
    r = subprocess.run([str(morphwing_bin), "monitor", "--url", "udpin:127.0.0.1:0", "--plain", "--limits", str(bad)],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and str(bad) in r.stderr and "limit_positive_g" in r.stderr, r.stderr
    r = subprocess.run([str(morphwing_bin), "monitor", "--url", "udpin:127.0.0.1:0", "--plain", "--rate", "NOPE=5"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "NOPE" in r.stderr, r.stderr
    r = subprocess.run([str(morphwing_bin), "monitor", "--rate", "ATTITUDE=5", "--plain"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode != 0 and "--url" in r.stderr, r.stderr

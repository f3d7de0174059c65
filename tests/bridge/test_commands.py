"""The node's MAVLink conversation with pymavlink peers: our HEARTBEAT and stream requests, the
`/uav/cmd/deploy_wing` service (COMMAND_LONG with retries until the COMMAND_ACK) and
`/wing/release`, `--gcs` forwarding both ways, MAVLink 2 signing, parameters, namespaces and
bad options."""

from __future__ import annotations

import hashlib
import subprocess
import threading
import time

import pytest

from bridgehelp import Collector, bridge, free_port, latched_qos  # noqa: F401 (fixture)
from conftest import require_env, wait_until

PASSPHRASE = "bridge signing"


class Vehicle(threading.Thread):
    """A pymavlink vehicle (mavutil, MAVLink 2): HEARTBEAT and ATTITUDE at 10 Hz, answers the
    wing deploy command after ignoring the first `ignore` transmissions (or never with
    `answer=False`), announces the release, answers COMMAND_LONG 512 with an ACK."""

    def __init__(self, url, ignore=0, key=None, answer=True, sysid=1):
        super().__init__(daemon=True)
        require_env()
        from pymavlink import mavutil

        self.m = mavutil.mavlink_connection(url, source_system=sysid, source_component=1)
        if key is not None:
            self.m.setup_signing(key, sign_outgoing=True, link_id=1, allow_unsigned_callback=lambda *_: False)
        self.ignore, self.answer = ignore, answer
        self.received, self.commands, self.sent = [], [], []
        self.released = False
        self.stop_flag = threading.Event()
        self.lock = threading.Lock()

    def send(self, msg):
        with self.lock:
            self.m.mav.send(msg)
            self.sent.append(bytes(msg.get_msgbuf()))

    def run(self):
        from pymavlink.dialects.v20 import ardupilotmega as m2

        mav = self.m.mav
        t0 = time.time()
        last = 0.0
        while not self.stop_flag.is_set():
            now = time.time()
            if now - last >= 0.1:
                last = now
                try:
                    self.send(mav.heartbeat_encode(m2.MAV_TYPE_FIXED_WING, m2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                   m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10, m2.MAV_STATE_ACTIVE))
                    self.send(mav.attitude_encode(int((now - t0) * 1000), 0.1, 0.2, 0.3, 0, 0, 0))
                except OSError:
                    pass
            msg = self.m.recv_match(blocking=True, timeout=0.02)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.received.append(msg)
            if msg.get_type() != "COMMAND_LONG":
                continue
            if msg.command == 512:
                self.send(mav.command_ack_encode(512, m2.MAV_RESULT_ACCEPTED, 0, 0, msg.get_srcSystem(),
                                                 msg.get_srcComponent()))
            if msg.command != 211:
                continue
            self.commands.append(msg)
            if not self.answer or len(self.commands) <= self.ignore:
                continue
            result = m2.MAV_RESULT_DENIED if self.released else m2.MAV_RESULT_ACCEPTED
            self.send(mav.command_ack_encode(211, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
            if not self.released:
                self.released = True
                tb = int((time.time() - t0) * 1000)
                for _ in range(3):  # the announcement repeats with the same instant
                    self.send(mav.named_value_int_encode(tb, b"WING_REL", 1))
                self.send(mav.statustext_encode(m2.MAV_SEVERITY_NOTICE, b"Wing released"))

    def stop(self):
        self.stop_flag.set()
        self.join(timeout=5)
        self.m.close()


@pytest.fixture
def vehicles():
    vs = []

    def start(*a, **kw):
        v = Vehicle(*a, **kw)
        v.start()
        vs.append(v)
        return v

    yield start
    for v in vs:
        v.stop()


def trigger_client(node, name="/uav/cmd/deploy_wing"):
    from std_srvs.srv import Trigger

    cli = node.create_client(Trigger, name)
    assert cli.wait_for_service(timeout_sec=30), f"service {name} not available"
    return cli


def call(cli, timeout=30):
    from std_srvs.srv import Trigger

    fut = cli.call_async(Trigger.Request())
    wait_until(fut.done, timeout, "the deploy_wing answer")
    return fut.result()


def test_deploy_service_retries_until_the_ack_and_release_is_published(bridge, vehicles, rclpy_node):
    require_env()
    from morphwing_msgs.msg import StatusText, VehicleState
    from std_msgs.msg import Empty

    n = rclpy_node("deployer")
    rel = Collector(n, Empty, "/wing/release")
    texts = Collector(n, StatusText, "/uav/statustext")
    state = Collector(n, VehicleState, "/uav/state", latched_qos())
    port = free_port()
    b = bridge("--url", f"udpin:127.0.0.1:{port}",
               ros=("-p", "command_ack_timeout:=0.4", "-p", "command_retries:=3"))
    rel.wait_matched()
    v = vehicles(f"udpout:127.0.0.1:{port}", ignore=2)
    wait_until(lambda: state.last() is not None and state.last().connected, 15, "connected")
    cli = trigger_client(n)
    r = call(cli)
    assert r.success, r.message
    assert "ACCEPTED by 1/1" in r.message
    # Two ignored transmissions, then the ACK: confirmation 0, 1, 2; the gripper release.
    assert [c.confirmation for c in v.commands][:3] == [0, 1, 2]
    assert all((c.param1, c.param2, c.target_system, c.target_component) == (1.0, 0.0, 1, 1) for c in v.commands)
    assert all(c.get_srcSystem() == 1 and c.get_srcComponent() == 191 for c in v.commands)
    rel.wait_count(1, 10, "/wing/release")
    wait_until(lambda: any(t.text == "Wing released" for t in texts.all()), 10, "the release STATUSTEXT")
    time.sleep(1.0)
    assert len(rel) == 1, "the repeated announcement must give one /wing/release"
    # A second deploy: the vehicle says DENIED, the service says why.
    r = call(cli)
    assert not r.success and "DENIED" in r.message and "already released" in r.message

    # Our own traffic: HEARTBEAT at 1 Hz as an onboard computer, stream requests on connect.
    hbs = [m for m in v.received if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191]
    assert len(hbs) >= 2 and all(h.type == 18 and h.autopilot == 8 for h in hbs)  # ONBOARD_CONTROLLER, INVALID
    intervals = {int(m.param1): m.param2 for m in v.received if m.get_type() == "COMMAND_LONG" and m.command == 511}
    assert intervals.get(30) == pytest.approx(20000.0) and intervals.get(105) == pytest.approx(20000.0)
    assert intervals.get(33) == pytest.approx(100000.0) and intervals.get(74) == pytest.approx(100000.0)
    assert any(m.get_type() == "REQUEST_DATA_STREAM" for m in v.received)
    assert b.alive()


def test_deploy_times_out_without_an_answer(bridge, vehicles, rclpy_node):
    n = rclpy_node("deployer2")
    port = free_port()
    bridge("--url", f"udpin:127.0.0.1:{port}", "--no-stream-requests",
           ros=("-p", "command_ack_timeout:=0.3", "-p", "command_retries:=2"))
    v = vehicles(f"udpout:127.0.0.1:{port}", answer=False)
    cli = trigger_client(n)
    wait_until(lambda: v.received, 10, "the bridge's first frame at the vehicle")
    t0 = time.monotonic()
    r = call(cli)
    dt = time.monotonic() - t0
    assert not r.success and "after 3 transmissions" in r.message, r.message
    assert 0.85 <= dt < 5.0, dt
    assert len(v.commands) == 3


def test_gcs_sees_vehicle_frames_byte_for_byte_and_its_commands_reach_the_vehicle(bridge, vehicles):
    require_env()
    from pymavlink import mavutil

    port, gport = free_port(), free_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gport}", source_system=255, source_component=190)
    bridge("--url", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gport}", "--no-stream-requests")
    v = vehicles(f"udpout:127.0.0.1:{port}")
    frames, acks = [], []
    sent_cmd = False
    t0 = time.time()
    while time.time() - t0 < 4.0:
        msg = gcs.recv_match(blocking=True, timeout=0.05)
        if msg is None or msg.get_type() == "BAD_DATA":
            continue
        frames.append(bytes(msg.get_msgbuf()))
        if msg.get_type() == "COMMAND_ACK" and msg.command == 512:
            acks.append(msg)
        if not sent_cmd:
            gcs.mav.command_long_send(1, 1, 512, 0, 30, 0, 0, 0, 0, 0, 0)  # REQUEST_MESSAGE ATTITUDE
            sent_cmd = True
    gcs.close()
    with v.lock:
        sent = set(v.sent)
    assert len(frames) > 40
    changed = [f.hex() for f in frames if f not in sent]
    assert not changed, f"frames changed on the way to the GCS: {changed[:3]}"
    cmds = [m for m in v.received if m.get_type() == "COMMAND_LONG" and m.command == 512]
    assert cmds and cmds[0].get_srcSystem() == 255 and cmds[0].get_srcComponent() == 190
    assert acks and acks[0].target_system == 255, "the vehicle's ACK must reach the GCS"


def test_signing_accepts_signed_and_rejects_unsigned_and_wrong_keys(bridge, vehicles, rclpy_node, tmp_path):
    require_env()
    from morphwing_msgs.msg import LinkStatus, VehicleState

    key = hashlib.sha256(PASSPHRASE.encode("ascii")).digest()  # MAVProxy's `signing setup`
    kf = tmp_path / "key"
    kf.write_text(PASSPHRASE + "\n")
    n = rclpy_node("signing_watch")

    # Signed vehicle: accepted; our frames are signed and pymavlink verifies them.
    port = free_port()
    state = Collector(n, VehicleState, "/signed/state", latched_qos())
    link = Collector(n, LinkStatus, "/signed/link")
    bridge("--url", f"udpin:127.0.0.1:{port}", "--signing-key", kf, ros=("-r", "__ns:=/signed"))
    v = vehicles(f"udpout:127.0.0.1:{port}", key=key)
    wait_until(lambda: state.last() is not None and state.last().connected, 15, "connected with signing")
    wait_until(lambda: link.last() is not None and link.last().frames_received > 20, 10, "signed frames counted")
    assert link.last().signature_errors == 0
    ours = [m for m in v.received if m.get_srcComponent() == 191]
    assert ours and all(m._signed for m in ours), "our frames must be signed"
    assert all(m.get_type() != "BAD_DATA" for m in v.received)

    # Unsigned vehicle, and a vehicle with another key: every frame rejected and counted.
    for ns, vkey in (("/unsigned", None), ("/wrongkey", hashlib.sha256(b"other").digest())):
        port = free_port()
        st = Collector(n, VehicleState, f"{ns}/state", latched_qos())
        lk = Collector(n, LinkStatus, f"{ns}/link")
        bridge("--url", f"udpin:127.0.0.1:{port}", "--signing-key", kf, ros=("-r", f"__ns:={ns}"))
        lk.wait_matched()
        vehicles(f"udpout:127.0.0.1:{port}", key=vkey)
        wait_until(lambda: lk.last() is not None and lk.last().signature_errors >= 20, 15,
                   f"{ns}: rejected frames counted")
        assert lk.last().frames_received == 0
        assert all(not s.connected for s in st.all()), f"{ns}: a rejected HEARTBEAT connected the link"


def test_namespace_remap_params_file_and_live_parameter_change(bridge, vehicles, rclpy_node, tmp_path):
    """`-r __ns:=/flight` moves every relative topic and the service; /wing/release and
    /diagnostics stay absolute; a params file sets url and target_system (the command line gives
    none); setting target_system at run time restarts the link for the new vehicle."""
    require_env()
    from diagnostic_msgs.msg import DiagnosticArray
    from morphwing_msgs.msg import VehicleState
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    port = free_port()
    params = tmp_path / "bridge.yaml"
    params.write_text(
        "/**:\n  ros__parameters:\n"
        f"    url: udpin:127.0.0.1:{port}\n    target_system: 2\n    request_streams: false\n")
    n = rclpy_node("ns_watch")
    state = Collector(n, VehicleState, "/flight/state", latched_qos())
    diag = Collector(n, DiagnosticArray, "/diagnostics")
    b = bridge(ros=("-r", "__ns:=/flight", "--params-file", params))
    v2 = vehicles(f"udpout:127.0.0.1:{port}", sysid=2)
    wait_until(lambda: state.last() is not None and state.last().connected and state.last().sysid == 2, 15,
               "vehicle 2 connected on /flight/state")
    diag.wait_count(1, 10, "/diagnostics (absolute)")
    assert any(s.name.startswith("/flight/mavlink_bridge:") for s in diag.last().status)
    names = dict(n.get_topic_names_and_types())
    assert "/flight/imu/data" in names and "/flight/mavlink/from" in names and "/wing/release" in names
    assert not any(t.startswith("/uav/") for t in names)
    cli = trigger_client(n, "/flight/cmd/deploy_wing")
    r = call(cli)
    assert r.success, r.message

    # Run-time change: target_system 3 -> the link restarts, vehicle 3 is the one converted.
    v2.stop()
    v3 = vehicles(f"udpout:127.0.0.1:{port}", sysid=3)
    setp = n.create_client(SetParameters, "/flight/mavlink_bridge/set_parameters")
    assert setp.wait_for_service(timeout_sec=20)
    req = SetParameters.Request(parameters=[Parameter(
        name="target_system", value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=3))])
    fut = setp.call_async(req)
    wait_until(fut.done, 10, "set_parameters")
    assert fut.result().results[0].successful, fut.result().results[0].reason
    wait_until(lambda: state.last().sysid == 3 and state.last().connected, 15, "vehicle 3 connected after the change")
    # A bad value is refused by the parameter service, naming the problem.
    req = SetParameters.Request(parameters=[Parameter(
        name="url", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="udp:nowhere"))])
    fut = setp.call_async(req)
    wait_until(fut.done, 10, "set_parameters")
    res = fut.result().results[0]
    assert not res.successful and "udp:nowhere" in res.reason, res.reason
    assert "restarting the MAVLink link" in b.log_text()
    v3.stop()


@pytest.mark.parametrize("args,needle", [
    ([], "no vehicle link"),
    (["--url", "udp:127.0.0.1:5"], "udp:127.0.0.1:5"),
    (["--url", "tcpin:127.0.0.1:99999"], "99999"),
    (["--url", "udpin:127.0.0.1:0", "--signing-key", "/nonexistent/key.txt"], "/nonexistent/key.txt"),
    (["--url", "udpin:127.0.0.1:0", "--rate", "NOSUCHMSG=5"], "NOSUCHMSG"),
    (["--url", "udpin:127.0.0.1:0", "--ros-args", "-p", "target_system:=0"], "target_system"),
])
def test_bad_options_fail_with_a_clear_message(morphwing_bin, domain_id, args, needle):
    r = subprocess.run([str(morphwing_bin), "node", "mavlink-bridge", *args], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode != 0
    assert needle in r.stderr, r.stderr
    assert "panicked" not in r.stderr


def test_address_in_use_is_a_clear_error(morphwing_bin, domain_id):
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    r = subprocess.run([str(morphwing_bin), "node", "mavlink-bridge", "--url", f"udpin:127.0.0.1:{port}"],
                       capture_output=True, text=True, timeout=60)
    s.close()
    assert r.returncode != 0 and f"udpin:127.0.0.1:{port}" in r.stderr and "in use" in r.stderr, r.stderr

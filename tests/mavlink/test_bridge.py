"""The bridge core with pymavlink as the vehicle and as the ground station, over real UDP and
TCP sockets on localhost: state and conversions, stream requests, the deploy command with its
ACK and retries, the release event, --gcs forwarding (byte-exact), signing, TCP reconnect."""

from __future__ import annotations

import hashlib
import json
import os
import socket
import subprocess
import threading
import time

from mwtool import tool

# pymavlink's mavutil speaks MAVLink 2 (with message extensions) only when this is set before it
# is imported.
os.environ["MAVLINK20"] = "1"

PASSPHRASE = "bridge signing"


def free_port(kind=socket.SOCK_DGRAM):
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


class Vehicle(threading.Thread):
    """A pymavlink vehicle: HEARTBEAT and ATTITUDE at 10 Hz, answers the wing deploy command
    (after ignoring the first `ignore` transmissions), announces the release."""

    def __init__(self, url, ignore=0, key=None, duration=6.0):
        super().__init__(daemon=True)
        from pymavlink import mavutil

        self.m = mavutil.mavlink_connection(url, source_system=1, source_component=1)
        if key is not None:
            self.m.setup_signing(key, sign_outgoing=True, link_id=1, allow_unsigned_callback=lambda *_: False)
        self.ignore = ignore
        self.duration = duration
        self.received = []
        self.commands = []
        self.sent_bytes = []
        self.released = False
        self.stop = False

    def send(self, msg):
        self.m.mav.send(msg)
        self.sent_bytes.append(bytes(msg.get_msgbuf()))

    def run(self):
        mav = self.m.mav
        from pymavlink.dialects.v20 import ardupilotmega as m2

        t0 = time.time()
        last = 0
        while time.time() - t0 < self.duration and not self.stop:
            now = time.time()
            if now - last >= 0.1:
                last = now
                try:
                    self.send(mav.heartbeat_encode(m2.MAV_TYPE_FIXED_WING, m2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                   m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 10, m2.MAV_STATE_ACTIVE))
                    self.send(mav.attitude_encode(int((now - t0) * 1000), 0.1, 0.2, 0.3, 0, 0, 0))
                except OSError:
                    pass  # udpin vehicle before the bridge spoke
            msg = self.m.recv_match(blocking=True, timeout=0.02)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.received.append(msg)
            if msg.get_type() == "COMMAND_LONG" and msg.command == 211:
                self.commands.append(msg)
                if len(self.commands) <= self.ignore:
                    continue
                result = m2.MAV_RESULT_DENIED if self.released else m2.MAV_RESULT_ACCEPTED
                self.send(mav.command_ack_encode(211, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
                if not self.released:
                    self.released = True
                    tb = int((time.time() - t0) * 1000)
                    for _ in range(3):  # the announcement repeats with the same instant
                        self.send(mav.named_value_int_encode(tb, b"WING_REL", 1))
                    self.send(mav.statustext_encode(m2.MAV_SEVERITY_NOTICE, b"Wing released"))


def bridge(*args, duration=5.0):
    p = subprocess.Popen([str(tool()), "bridge", "--duration", str(duration), *map(str, args)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return p


def lines_of(p, timeout=30):
    out, err = p.communicate(timeout=timeout)
    assert p.returncode == 0, err[-3000:]
    return [json.loads(l) for l in out.splitlines() if l.strip()], err


def test_state_deploy_release_gcs_forwarding(tmp_path):
    port, gport = free_port(), free_port()
    from pymavlink import mavutil

    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gport}", source_system=255, source_component=190)
    b = bridge("--url", f"udpin:127.0.0.1:{port}", "--gcs", f"udpout:127.0.0.1:{gport}",
               "--deploy-after", "2.0", "--ack-timeout", "0.4", "--retries", "3",
               "--topics", "state,/wing/release,link,statustext,imu/data", duration=5.0)
    time.sleep(0.3)
    v = Vehicle(f"udpout:127.0.0.1:{port}", ignore=2, duration=5.0)
    v.start()
    # The GCS: collect forwarded frames, and send one command to the vehicle after it spoke.
    gcs_frames = []
    sent_cmd = False
    t0 = time.time()
    while time.time() - t0 < 4.5:
        msg = gcs.recv_match(blocking=True, timeout=0.05)
        if msg is None or msg.get_type() == "BAD_DATA":
            continue
        gcs_frames.append(bytes(msg.get_msgbuf()))
        if not sent_cmd:
            gcs.mav.command_long_send(1, 1, 512, 0, 30, 0, 0, 0, 0, 0, 0)  # REQUEST_MESSAGE ATTITUDE
            sent_cmd = True
    lines, err = lines_of(b)
    v.join(timeout=5)

    states = [l["msg"] for l in lines if l.get("topic") == "state"]
    assert states and states[-1]["connected"] and states[-1]["mode"] == "AUTO", err[-2000:]
    imu = [l["msg"] for l in lines if l.get("topic") == "imu/data"]
    assert len(imu) >= 10
    deploy = [l["deploy"] for l in lines if "deploy" in l]
    assert deploy == [{"ok": True, "result": 0, "command": 211}], (deploy, err[-2000:])
    # Two ignored transmissions, then the ACK: confirmation counts 0, 1, 2.
    # (a 4th transmission may cross the ACK on a slow machine; it is answered DENIED and ignored)
    assert [c.confirmation for c in v.commands][:3] == [0, 1, 2]
    assert all((c.param1, c.param2) == (1.0, 0.0) for c in v.commands)
    assert len([l for l in lines if l.get("topic") == "/wing/release"]) == 1
    assert any(l["msg"]["text"] == "Wing released" for l in lines if l.get("topic") == "statustext")
    # Our HEARTBEAT as an onboard computer, and the stream-rate requests.
    hbs = [m for m in v.received if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 191]
    assert len(hbs) >= 3 and hbs[0].type == 18  # MAV_TYPE_ONBOARD_CONTROLLER
    intervals = [m for m in v.received if m.get_type() == "COMMAND_LONG" and m.command == 511]
    assert {int(m.param1) for m in intervals} >= {30, 33, 74}
    # --gcs: the vehicle's frames reach the ground station byte for byte; its command reaches
    # the vehicle.
    vehicle_frames = set(v.sent_bytes)
    assert len(gcs_frames) > 20
    changed = [f.hex() for f in gcs_frames if f not in vehicle_frames]
    assert not changed, f"frames changed on the way to the GCS: {changed[:3]}"
    assert any(m.get_type() == "COMMAND_LONG" and m.command == 512 and m.get_srcSystem() == 255
               for m in v.received)
    links = [l["msg"] for l in lines if l.get("topic") == "link"]
    assert links[-1]["connected"] and links[-1]["crc_errors"] == 0 and links[-1]["frames_lost"] == 0
    gcs.close()


def test_deploy_denied_when_already_released_and_timeout_without_vehicle(tmp_path):
    port = free_port()
    b = bridge("--url", f"udpin:127.0.0.1:{port}", "--deploy-after", "1.0", "--ack-timeout", "0.3",
               "--retries", "1", "--topics", "none", duration=3.0)
    time.sleep(0.3)
    v = Vehicle(f"udpout:127.0.0.1:{port}", duration=3.0)
    v.released = True
    v.start()
    lines, err = lines_of(b)
    assert [l["deploy"]["result"] for l in lines if "deploy" in l] == [2]  # DENIED

    b = bridge("--url", f"udpin:127.0.0.1:{free_port()}", "--deploy-after", "0.2", "--ack-timeout", "0.3",
               "--retries", "2", "--topics", "none", duration=2.0)
    lines, err = lines_of(b)
    d = [l["deploy"] for l in lines if "deploy" in l][0]
    assert not d["ok"] and "after 3 transmissions" in d["error"]


def test_signing_accepted_and_rejected(tmp_path):
    key = hashlib.sha256(PASSPHRASE.encode("ascii")).digest()
    kf = tmp_path / "key"
    kf.write_text(PASSPHRASE + "\n")
    # Signed vehicle: accepted; our frames are signed and pymavlink verifies them.
    port = free_port()
    b = bridge("--url", f"udpin:127.0.0.1:{port}", "--key", kf, "--topics", "state,link", duration=3.0)
    time.sleep(0.3)
    v = Vehicle(f"udpout:127.0.0.1:{port}", key=key, duration=3.0)
    v.start()
    lines, err = lines_of(b)
    v.join(timeout=5)
    assert [l for l in lines if l.get("topic") == "state"], err[-2000:]
    assert [l["msg"]["signature_errors"] for l in lines if l.get("topic") == "link"][-1] == 0
    ours = [m for m in v.received if m.get_srcComponent() == 191]
    assert ours and all(m._signed for m in ours)
    # Unsigned vehicle: every frame rejected and counted, no state.
    port = free_port()
    b = bridge("--url", f"udpin:127.0.0.1:{port}", "--key", kf, "--topics", "state,link", duration=2.5)
    time.sleep(0.3)
    v = Vehicle(f"udpout:127.0.0.1:{port}", duration=2.5)
    v.start()
    lines, err = lines_of(b)
    assert not [l for l in lines if l.get("topic") == "state"]
    link = [l["msg"] for l in lines if l.get("topic") == "link"][-1]
    assert link["signature_errors"] >= 20 and link["frames_received"] == 0


def test_tcp_client_reconnects_after_the_server_drops(tmp_path):
    port = free_port(socket.SOCK_STREAM)
    b = bridge("--url", f"tcpout:127.0.0.1:{port}", "--topics", "link,state", duration=6.0)
    v = Vehicle(f"tcpin:127.0.0.1:{port}", duration=1.5)
    v.start()
    v.join(timeout=5)
    v.m.close()
    time.sleep(0.5)
    v2 = Vehicle(f"tcpin:127.0.0.1:{port}", duration=2.5)
    v2.start()
    lines, err = lines_of(b)
    links = [l["msg"] for l in lines if l.get("topic") == "link"]
    assert links[-1]["reconnects"] >= 1, err[-2000:]
    assert links[-1]["connected"]
    # Frames arrived over both connections.
    assert links[-1]["frames_received"] > 40

"""Bad input and link health through the running node, with pymavlink-built frames and rclpy
subscribers: a valid stream interleaved with every kind of junk (TCP), random datagrams (UDP),
sequence gaps across the 255 -> 0 wrap, heartbeat loss, TCP reconnection, a serial port (a
pseudo-terminal), and 1 kHz telemetry with nothing dropped."""

from __future__ import annotations

import os
import random
import socket
import threading
import time

import pytest

from bridgehelp import Collector, Encoder, UdpVehicle, bridge, diag_values, free_port, latched_qos, reliable_qos  # noqa: F401 (fixture)
from conftest import require_env, wait_until


def good_frames(n, sysid=1, compid=1, start_seq=0):
    """n valid frames of one system: ATTITUDE (every other one MAVLink 1), VFR_HUD, HEARTBEAT."""
    enc = Encoder(sysid, compid)
    enc.mav.seq = start_seq
    m2 = enc.m2
    out = []
    for i in range(n):
        if i % 3 == 0:
            out.append(enc.attitude(i, 0.1, 0.2, 0.3, 0, 0, 0, force_mavlink1=(i % 6 == 0)))
        elif i % 3 == 1:
            out.append(enc.vfr_hud(20.0, 21.0, 90, 50, 100.0, 1.0))
        else:
            out.append(enc.heartbeat(m2.MAV_TYPE_FIXED_WING, m2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 10, 4))
    return out


@pytest.fixture
def watch(rclpy_node):
    require_env()
    from diagnostic_msgs.msg import DiagnosticArray
    from morphwing_msgs.msg import LinkStatus, MavlinkFrame, VehicleState
    from sensor_msgs.msg import Imu

    n = rclpy_node("link_watcher")
    cols = {
        "from": Collector(n, MavlinkFrame, "/uav/mavlink/from", reliable_qos(50000)),
        "link": Collector(n, LinkStatus, "/uav/link"),
        "diag": Collector(n, DiagnosticArray, "/diagnostics"),
        "imu": Collector(n, Imu, "/uav/imu/data"),
        "state": Collector(n, VehicleState, "/uav/state", latched_qos()),
    }
    return cols


def matched(cols, *names):
    """Waits until the bridge's writers and this node's readers have discovered each other.

    A reader seeing the writer (`wait_matched`) is only half of it: discovery runs in each
    direction on its own, and the bridge's (volatile) writers send nothing to a reader they have
    not discovered yet; between Fast DDS and RustDDS the second half can lag by seconds under
    load. /uav/link comes every second, so its first message proves the bridge has matched this
    node's readers (announced together, before the bridge started)."""
    for k in names or cols:
        cols[k].wait_matched()
    cols["link"].wait_count(1, 30, "the first /uav/link (the bridge has discovered our readers)")


def wait_link(cols, pred, timeout, what):
    """Waits for a LinkStatus satisfying pred (LinkStatus is published at 1 Hz); returns the
    latest one that does."""
    def find():
        ok = [m for m in cols["link"].all() if pred(m)]
        return ok[-1] if ok else None

    return wait_until(find, timeout, what)


def test_valid_stream_interleaved_with_junk_every_frame_arrives_each_kind_counted(bridge, watch):
    from pymavlink.dialects.v20.ardupilotmega import x25crc

    good = good_frames(60)
    others = good_frames(10, sysid=42, compid=7)  # valid frames of a system we do not bridge
    rnd = random.Random(7)
    stream = bytearray()
    expected_from = []  # what /uav/mavlink/from must carry, in order
    kinds = {"junk": 0, "crc": 0, "truncated": 0, "bad_length": 0, "unknown": 0, "incompat": 0}
    for i, g in enumerate(good):
        stream += g
        expected_from.append(g)
        if i % 6 == 3:
            o = others[i // 6]
            stream += o
            expected_from.append(o)
        k = i % 6
        if k == 0:  # random bytes without start markers
            stream += bytes(rnd.choice([b for b in range(256) if b not in (0xFD, 0xFE)]) for _ in range(7))
            kinds["junk"] += 1
        elif k == 1:  # bad checksum: a copy of a frame with a flipped payload byte
            b = bytearray(good[(i + 1) % len(good)])
            b[len(b) // 2] ^= 0x10
            stream += b
            kinds["crc"] += 1
        elif k == 2:  # truncated frame, the next valid frame starts inside it
            stream += good[(i + 2) % len(good)][:9]
            kinds["truncated"] += 1
        elif k == 3:  # unknown message id 60000 (MAVLink 2): kept raw, CRC unverifiable
            b = bytearray(good[1])  # a v2 VFR_HUD
            b[7:10] = bytes([0x60, 0xEA, 0x00])
            stream += b
            expected_from.append(bytes(b))
            kinds["unknown"] += 1
        elif k == 4:  # MAVLink 2 start with incompat flags we do not support
            stream += bytes([0xFD, 0x05, 0x04, 0x00, 0x00])
            kinds["incompat"] += 1
        else:  # wrong length with a correct checksum: a MAVLink 1 HEARTBEAT of 4 bytes
            body = bytes([4, 0, 1, 1, 0, 1, 2, 3, 4])
            crc = x25crc(body)
            crc.accumulate(bytes([50]))
            stream += bytes([0xFE]) + body + crc.crc.to_bytes(2, "little")
            kinds["bad_length"] += 1

    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    port = srv.getsockname()[1]
    b = bridge("--url", f"tcpout:127.0.0.1:{port}", "--no-stream-requests")
    matched(watch)
    srv.settimeout(30)
    conn, _ = srv.accept()
    # Odd-sized writes, so that frames and junk are split across reads.
    pos, sizes = 0, [1, 7, 64, 3, 250, 13]
    k = 0
    while pos < len(stream):
        n = sizes[k % len(sizes)]
        conn.sendall(stream[pos:pos + n])
        pos += n
        k += 1
        time.sleep(0.001)
    watch["from"].wait_count(len(expected_from), 20,
                             f"{len(expected_from)} frames on /uav/mavlink/from (have {len(watch['from'])})")
    time.sleep(0.5)
    got = [bytes(m.data) for m in watch["from"].all()]
    assert got == expected_from, "frames lost, changed, reordered or invented"
    # MavlinkFrame fields describe the frame.
    m0 = watch["from"].all()[0]
    assert (m0.sysid, m0.compid, m0.msgid, m0.version, m0.is_signed) == (1, 1, 30, 1, False)
    assert m0.header.frame_id == f"tcpout:127.0.0.1:{port}"
    # Frames of system 42 are raw-only: ATTITUDE of 1/1 gives imu/data, 42's does not.
    wait_until(lambda: len(watch["imu"]) >= 20, 10, "imu/data")
    time.sleep(0.3)
    assert len(watch["imu"]) == 20

    link = wait_link(watch, lambda m: m.frames_received == len(good) + len(others), 10,
                     "a LinkStatus counting every valid frame")
    assert link.crc_errors == kinds["crc"]
    assert link.unknown_msgids == kinds["unknown"]
    assert link.parse_errors == kinds["junk"] + kinds["incompat"] + kinds["truncated"] + kinds["bad_length"]
    assert link.frames_lost == 0
    assert link.bytes_received == len(stream)
    peers = {(p.sysid, p.compid): p for p in link.peers}
    assert peers[(1, 1)].frames_received == 60 and peers[(42, 7)].frames_received == 10
    assert peers[(1, 1)].crc_errors == kinds["crc"]  # the corrupted copies carry 1/1's header
    # /diagnostics breaks the parse errors down.
    wait_until(lambda: watch["diag"].last() is not None
               and (diag_values(watch["diag"].last(), "FCU connection")[0] or {}).get("Received packets") == "70",
               10, "diagnostics counting every valid frame")
    d, status = diag_values(watch["diag"].last(), "FCU connection")
    assert status.name == "/uav/mavlink_bridge: FCU connection"
    assert d["CRC errors"] == str(kinds["crc"]) and d["Truncated frames"] == str(kinds["truncated"])
    assert d["Bad lengths"] == str(kinds["bad_length"]) and d["Unknown message ids"] == str(kinds["unknown"])
    assert d["Junk bytes"] == str(7 * kinds["junk"] + 5 * kinds["incompat"])
    conn.close()
    srv.close()
    assert b.alive()


def test_random_datagrams_never_stop_the_valid_frames(bridge, watch):
    """UDP: random datagrams (with start markers), cut frames, concatenations, empty datagrams,
    between valid ones. Every valid frame arrives, in order; anything else on mavlink/from is a
    frame of an id the dialect does not know (kept raw, as the parser documents)."""
    from pymavlink.dialects.v20 import ardupilotmega as m2

    rnd = random.Random(11)
    good = good_frames(300)
    port = free_port()
    b = bridge("--url", f"udpin:127.0.0.1:{port}", "--no-stream-requests")
    matched(watch, "from", "link")
    veh = UdpVehicle(port)
    sent = 0
    for i, g in enumerate(good):
        kind = i % 5
        if kind == 0:
            junk = bytes(rnd.getrandbits(8) for _ in range(rnd.randint(1, 300)))
        elif kind == 1:
            junk = bytes(rnd.choice((0xFD, 0xFE, rnd.getrandbits(8))) for _ in range(rnd.randint(1, 64)))
        elif kind == 2:
            gg = good[rnd.randrange(len(good))]
            junk = gg[: rnd.randint(1, len(gg) - 1)]
        elif kind == 3:
            junk = b""
        else:
            gg = bytearray(good[rnd.randrange(len(good))])
            gg[rnd.randrange(len(gg))] ^= 1 << rnd.randrange(8)
            junk = bytes(gg)
        veh.send(junk)
        veh.send(g)
        sent += len(junk) + len(g)
        if i % 20 == 0:
            time.sleep(0.005)
    big = bytes(rnd.getrandbits(8) for _ in range(60000))
    veh.send(big)
    sent += len(big)
    tail = good_frames(3, start_seq=44)
    for t in tail:
        veh.send(t)
        sent += len(t)
    watch["from"].wait_count(len(good) + 3, 20, "every valid frame on mavlink/from")
    link = wait_link(watch, lambda m: m.bytes_received == sent, 10, "LinkStatus counting every byte sent")
    got = [bytes(m.data) for m in watch["from"].all()]
    want = good + tail
    it = iter(got)
    assert all(any(x == w for x in it) for w in want), "a valid frame is missing or out of order"
    known = set(m2.mavlink_map)
    extra = [m for m in watch["from"].all() if bytes(m.data) not in set(want)]
    assert all(m.msgid not in known for m in extra), [m.msgid for m in extra]
    assert link.frames_received >= len(want)
    assert link.crc_errors > 0 and link.parse_errors > 0
    assert b.alive()
    veh.close()


def test_sequence_gaps_across_the_wrap_are_exact_in_link_status(bridge, watch):
    frames = good_frames(300, start_seq=200)
    drop = {10, 11, 12, 54, 55, 56, 57, 100, 250}  # indices; 55 is seq 255, 56 is seq 0
    other = good_frames(20, sysid=2, compid=1, start_seq=250)
    drop_other = {5, 6, 7}  # seq 255, 0, 1
    port = free_port()
    bridge("--url", f"udpin:127.0.0.1:{port}", "--no-stream-requests")
    matched(watch, "link", "from")
    veh = UdpVehicle(port)
    n = 0
    for i, f in enumerate(frames):
        if i not in drop:
            veh.send(f)
            n += 1
        if i < len(other) and i not in drop_other:
            veh.send(other[i])
            n += 1
        time.sleep(0.0005)
    watch["from"].wait_count(n, 20, "every frame sent")
    link = wait_link(watch, lambda m: m.frames_received == n, 10, "LinkStatus with every frame")
    peers = {(p.sysid, p.compid): p for p in link.peers}
    assert peers[(1, 1)].frames_lost == len(drop)
    assert peers[(1, 1)].frames_received == 300 - len(drop)
    assert abs(peers[(1, 1)].loss_fraction - len(drop) / 300) < 1e-12
    assert peers[(2, 1)].frames_lost == 3 and peers[(2, 1)].frames_received == 17
    assert link.frames_lost == len(drop) + 3
    assert abs(link.loss_fraction - (len(drop) + 3) / (n + len(drop) + 3)) < 1e-12
    veh.close()


def test_heartbeat_loss_and_return_are_published(bridge, watch):
    """connected -> lost after heartbeat_timeout without HEARTBEAT (state latched, link, and the
    log), and back on the next HEARTBEAT."""
    port = free_port()
    b = bridge("--url", f"udpin:127.0.0.1:{port}", "--no-stream-requests", "--heartbeat-timeout", "1.0")
    matched(watch, "state", "link")
    veh = UdpVehicle(port)
    enc = Encoder()
    hb = lambda: enc.heartbeat(1, 3, 0, 10, 4)
    for _ in range(3):
        veh.send(hb())
        time.sleep(0.3)
    wait_until(lambda: watch["state"].last() is not None and watch["state"].last().connected, 10, "connected")
    wait_link(watch, lambda m: m.connected and m.heartbeat_age < 1.0, 5, "LinkStatus connected")
    wait_until(lambda: not watch["state"].last().connected, 5, "the state after the heartbeat timeout")
    lk = wait_link(watch, lambda m: not m.connected, 5, "LinkStatus lost")
    assert lk.heartbeat_age >= 1.0
    veh.send(hb())
    wait_until(lambda: watch["state"].last().connected, 5, "connected again")
    log = b.log_text()
    assert "link lost" in log and log.count("link connected") >= 2, log[-2000:]
    veh.close()


def test_tcp_server_drop_reconnects_and_counts(bridge, watch):
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    srv.settimeout(30)
    port = srv.getsockname()[1]
    bridge("--url", f"tcpout:127.0.0.1:{port}", "--no-stream-requests")
    matched(watch, "link", "from")
    frames = good_frames(40)
    conn, _ = srv.accept()
    for f in frames[:20]:
        conn.sendall(f)
    watch["from"].wait_count(20, 10, "frames over the first connection")
    conn.close()  # the vehicle's side drops the connection
    conn, _ = srv.accept()  # the bridge reconnects by itself
    for f in frames[20:]:
        conn.sendall(f)
    watch["from"].wait_count(40, 10, "frames over the second connection")
    link = wait_link(watch, lambda m: m.frames_received == 40, 10, "LinkStatus")
    assert link.reconnects >= 1 and link.frames_lost == 0
    conn.close()
    srv.close()


def test_serial_port_on_a_pseudo_terminal(bridge, watch):
    """serial:PORT:BAUD through the node, on a pty pair (os.openpty: the master end plays the
    vehicle's radio)."""
    import tty

    master, slave = os.openpty()
    tty.setraw(master)
    path = os.ttyname(slave)
    try:
        bridge("--url", f"serial:{path}:115200", "--no-stream-requests")
        matched(watch, "from", "state")
        frames = good_frames(30)
        stop = threading.Event()

        def reader():  # drain what the bridge sends (its HEARTBEAT), as a radio would
            while not stop.is_set():
                try:
                    os.read(master, 4096)
                except OSError:
                    return

        t = threading.Thread(target=reader, daemon=True)
        t.start()
        for f in frames:
            os.write(master, f)
            time.sleep(0.002)
        watch["from"].wait_count(30, 15, "frames from the serial port")
        assert [bytes(m.data) for m in watch["from"].all()[:30]] == frames
        wait_until(lambda: watch["state"].last() is not None and watch["state"].last().connected, 10,
                   "connected over serial")
        assert watch["from"].all()[0].header.frame_id == f"serial:{path}:115200"
        stop.set()
    finally:
        os.close(master)
        os.close(slave)


_PACED_SENDER = """
import socket, sys, time
port, rate = int(sys.argv[1]), float(sys.argv[2])
data = sys.stdin.buffer.read()
ticks, pos = [], 0
while pos < len(data):
    count = data[pos]
    pos += 1
    frames = []
    for _ in range(count):
        n = int.from_bytes(data[pos:pos + 2], "little")
        frames.append(data[pos + 2:pos + 2 + n])
        pos += 2 + n
    ticks.append(frames)
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
addr = ("127.0.0.1", port)
t0 = time.perf_counter()
for k, frames in enumerate(ticks):
    for f in frames:
        s.sendto(f, addr)
    d = t0 + (k + 1) / rate - time.perf_counter()
    if d > 0:
        time.sleep(d)
print(time.perf_counter() - t0, flush=True)
"""


def paced_udp_send(port, ticks, rate) -> float:
    """Sends `ticks` (one tuple of frames each) to udpin:127.0.0.1:PORT at `rate` ticks/s from
    a process of its own; returns the seconds it took. Not from this process: its rclpy
    executor thread, busy with the thousands of messages a second the test receives, shares
    the interpreter lock with the sender and cannot let it keep the pace; nor by spinning on
    the clock, which would take a whole core of the machine from the bridge being measured (a
    sender that falls behind a moment catches up, the deadlines are absolute)."""
    import subprocess
    import sys

    blob = bytearray()
    for frames in ticks:
        blob.append(len(frames))
        for f in frames:
            blob += len(f).to_bytes(2, "little") + f
    r = subprocess.run([sys.executable, "-c", _PACED_SENDER, str(port), str(rate)], input=bytes(blob),
                       capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr.decode(errors="replace")
    return float(r.stdout.decode().strip())


def test_1khz_telemetry_nothing_dropped(bridge, watch):
    """1 kHz ATTITUDE + 1 kHz HIGHRES_IMU for 5 s: every frame reaches an rclpy subscriber of
    mavlink/from and every ATTITUDE an imu/data subscriber; the node reports nothing dropped."""
    port = free_port()
    b = bridge("--url", f"udpin:127.0.0.1:{port}", "--no-stream-requests")
    matched(watch, "from", "imu", "diag")
    enc = Encoder()
    seconds, rate = 5.0, 1000
    n = int(seconds * rate)
    ticks = [(enc.attitude(k, 0.1, 0.2, 0.3, float(k), 0, 0),
              enc.highres_imu(k, 0, 0, -9.8, 0, 0, 0, 0, 0, 0, 1000, 0, 0, 20, 0x3F)) for k in range(n)]
    elapsed = paced_udp_send(port, ticks, rate)
    assert elapsed < seconds * 1.2, f"the sender could not hold 1 kHz ({elapsed:.2f} s for {seconds} s)"
    watch["imu"].wait_count(n, 30, f"{n} imu/data messages (have {len(watch['imu'])})")
    watch["from"].wait_count(2 * n, 30, f"{2 * n} mavlink/from messages (have {len(watch['from'])})")
    xs = [m.angular_velocity.x for m in watch["imu"].all()]
    assert xs == [float(k) for k in range(n)], "imu/data lost or reordered messages"
    link = wait_link(watch, lambda m: m.frames_received == 2 * n, 10, "LinkStatus")
    assert link.frames_lost == 0
    wait_until(lambda: diag_values(watch["diag"].last(), "ROS publishing")[0] is not None, 10, "publishing status")
    d, s = diag_values(watch["diag"].last(), "ROS publishing")
    assert d["Dropped"] == "0", d
    assert b.alive()

"""Helpers of the mavlink_bridge node tests: the node as a process (`morphwing node
mavlink-bridge`), pymavlink as the independent MAVLink peer, rclpy subscriptions that keep
every message, and the QoS profiles the node publishes with."""

from __future__ import annotations

import os
import pathlib
import signal
import socket
import subprocess
import tempfile
import threading
import time

import pytest

from conftest import require_env, wait_until

# pymavlink's mavutil speaks MAVLink 2 (with message extensions) only when this is set before
# it is imported.
os.environ["MAVLINK20"] = "1"

G = 9.80665


def free_port(kind=socket.SOCK_DGRAM) -> int:
    s = socket.socket(socket.AF_INET, kind)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


class BridgeProc:
    """A running `morphwing node mavlink-bridge` with its log in a temporary file."""

    def __init__(self, binary, args, ros=()):
        argv = [str(binary), "node", "mavlink-bridge", *map(str, args)]
        if ros:
            argv += ["--ros-args", *map(str, ros)]
        self.argv = argv
        self.log = tempfile.NamedTemporaryFile(prefix="mavlink_bridge_", suffix=".log", delete=False)
        self.proc = subprocess.Popen(argv, stdout=self.log, stderr=self.log)

    def log_text(self) -> str:
        self.log.flush()
        return pathlib.Path(self.log.name).read_text(errors="replace")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout=15) -> int:
        """SIGINT (as Ctrl-C / ros2 launch): the node must exit 0 by itself."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
                pytest.fail(f"the bridge did not exit within {timeout} s of SIGINT:\n{self.log_text()[-3000:]}")
        return self.proc.returncode


@pytest.fixture
def bridge(morphwing_bin, domain_id):
    """Starts bridges on the test's domain; each is stopped with SIGINT at the end, and a crash
    (non-zero exit, a panic in the log) fails the test."""
    procs = []

    def start(*args, ros=()):
        b = BridgeProc(morphwing_bin, args, ros)
        procs.append(b)
        return b

    yield start
    problems = []
    for b in procs:
        was_alive = b.alive()
        rc = b.stop()
        log = b.log_text()
        if "panicked" in log:
            problems.append(f"{' '.join(b.argv)} panicked:\n{log[-3000:]}")
        elif was_alive and rc != 0:
            problems.append(f"{' '.join(b.argv)} exited {rc} on SIGINT:\n{log[-3000:]}")
    if problems:
        pytest.fail("\n\n".join(problems))


def latched_qos():
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def reliable_qos(depth=10000):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


class Collector:
    """An rclpy subscription that keeps every message with its local receive time."""

    def __init__(self, node, msg_type, topic, qos=None):
        self.topic = topic
        self.msgs = []
        self.times = []
        self.lock = threading.Lock()
        self.sub = node.create_subscription(msg_type, topic, self._cb, qos if qos is not None else reliable_qos())

    def _cb(self, m):
        t = time.time()
        with self.lock:
            self.msgs.append(m)
            self.times.append(t)

    def __len__(self):
        with self.lock:
            return len(self.msgs)

    def last(self):
        with self.lock:
            return self.msgs[-1] if self.msgs else None

    def all(self):
        with self.lock:
            return list(self.msgs)

    def wait_count(self, n, timeout=10.0, what=None):
        wait_until(lambda: len(self) >= n, timeout, what or f"{n} messages on {self.topic} (have {len(self)})")
        with self.lock:
            return self.msgs[n - 1]

    def wait_matched(self, timeout=30.0):
        wait_until(lambda: self.sub.get_publisher_count() > 0, timeout, f"the bridge's publisher of {self.topic}")


class Encoder:
    """A pymavlink encoder (ardupilotmega, MAVLink 2 unless `force_mavlink1=True` is passed to
    a *_encode'd pack) that returns each frame's bytes."""

    def __init__(self, sysid=1, compid=1):
        require_env()
        from pymavlink.dialects.v20 import ardupilotmega as m2

        self.m2 = m2
        self.mav = m2.MAVLink(None, srcSystem=sysid, srcComponent=compid)

    def pack(self, msg, force_mavlink1=False) -> bytes:
        """The frame of `msg` with the next sequence number (as MAVLink.send numbers them)."""
        buf = bytes(msg.pack(self.mav, force_mavlink1=force_mavlink1))
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf

    def __getattr__(self, name):
        # e.g. enc.attitude(...) -> bytes of an ATTITUDE frame
        f = getattr(self.mav, name + "_encode")

        def build(*args, force_mavlink1=False):
            return self.pack(f(*args), force_mavlink1=force_mavlink1)

        return build


class UdpVehicle:
    """A vehicle talking to a bridge that listens on udpin:127.0.0.1:PORT (raw UDP socket; the
    frames are pymavlink's)."""

    def __init__(self, port):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.addr = ("127.0.0.1", port)

    def send(self, data: bytes):
        self.sock.sendto(data, self.addr)

    def close(self):
        self.sock.close()


def ros_time_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def diag_values(diag_array, name_suffix):
    """The key/value dict of the status whose name ends with `name_suffix`."""
    for s in diag_array.status:
        if s.name.endswith(name_suffix):
            return {kv.key: kv.value for kv in s.values}, s
    return None, None

#!/usr/bin/env python3
"""Benchmark (not a test) of the mavlink_bridge node, in one run on this machine:

1. parse + convert + CDR-serialize rate of morphwing_mavlink on one core versus pymavlink's parse
   rate, on the same frames (tests/bench/mavlink/bench_parse.py, reused as is);
2. end-to-end latency UDP in -> bridge -> ROS 2 subscriber (p50, p99, max) at 1 kHz, for
   `morphwing node mavlink-bridge` and for a pymavlink + rclpy bridge doing the same
   ATTITUDE/HIGHRES_IMU -> Imu conversion (tests/bench/bridge/py_bridge.py), on the same frames,
   alternating rounds; with messages lost and the bridge process's CPU use.

    tests/bench/bridge/run.sh [--seconds 10] [--rounds 2] [--rate 1000]

The sender (a separate process) sends ATTITUDE + HIGHRES_IMU pairs at `--rate` Hz; ATTITUDE's
rollspeed carries the frame number (exact in float32), which comes back as
Imu.angular_velocity.x on `imu/data`. Latency = subscriber callback time - send time, both
CLOCK_MONOTONIC. The subscriber is rclpy (reliable, keep last 10000) in this process.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

os.environ["MAVLINK20"] = "1"
REPO = pathlib.Path(__file__).resolve().parents[3]
HERE = pathlib.Path(__file__).resolve().parent


def free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def sender(port: int, n: int, rate: float, out: str):
    """Sends n ATTITUDE + HIGHRES_IMU pairs at `rate` Hz; writes the send times [ns]."""
    from pymavlink.dialects.v20 import ardupilotmega as m2

    mav = m2.MAVLink(None, srcSystem=1, srcComponent=1)

    def frame(msg):
        b = bytes(msg.pack(mav))
        mav.seq = (mav.seq + 1) % 256
        return b

    frames = []
    for k in range(n):
        frames.append((frame(mav.attitude_encode(k, 0.1, 0.2, 0.3, float(k), 0.0, 0.0)),
                       frame(mav.highres_imu_encode(k, 0.5, -0.25, -9.8, 0.01, 0.02, 0.03, 0, 0, 0,
                                                    1000.0, 0.0, 0.0, 20.0, 0x3F))))
    hb = frame(mav.heartbeat_encode(1, 3, 0, 10, 4))
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    addr = ("127.0.0.1", port)
    s.sendto(hb, addr)
    times = [0] * n
    t0 = time.monotonic_ns()
    period = int(1e9 / rate)
    for k, (att, imu) in enumerate(frames):
        target = t0 + k * period
        while time.monotonic_ns() < target:
            pass
        s.sendto(imu, addr)
        times[k] = time.monotonic_ns()
        s.sendto(att, addr)
        if k % 1000 == 0:
            s.sendto(hb, addr)
    pathlib.Path(out).write_text(json.dumps(times))


def cpu_seconds(pid: int) -> float:
    try:
        f = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


class Sub:
    def __init__(self, node, topic):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Imu

        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self.recv = {}
        self.lock = threading.Lock()
        self.sub = node.create_subscription(Imu, topic, self.cb, qos)

    def cb(self, m):
        t = time.monotonic_ns()
        with self.lock:
            self.recv[int(m.angular_velocity.x)] = t


def run_one(kind, node, morphwing, seconds, rate, domain):
    import numpy as np

    port = free_port()
    ns = f"/bench_{kind}_{os.getpid()}"
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    log = tempfile.NamedTemporaryFile(prefix=f"bench_{kind}_", suffix=".log", delete=False)
    if kind == "morphwing":
        argv = [str(morphwing), "node", "mavlink-bridge", "--url", f"udpin:127.0.0.1:{port}",
                "--no-stream-requests", "--ros-args", "-r", f"__ns:={ns}"]
    else:
        argv = [sys.executable, str(HERE / "py_bridge.py"), "--url", f"udpin:127.0.0.1:{port}", "--namespace", ns]
    sub = Sub(node, f"{ns}/imu/data")
    p = subprocess.Popen(argv, stdout=log, stderr=log, env=env)
    try:
        t_end = time.monotonic() + 60
        while sub.sub.get_publisher_count() == 0:
            if time.monotonic() > t_end or p.poll() is not None:
                raise RuntimeError(f"{kind} bridge did not come up:\n{pathlib.Path(log.name).read_text()[-2000:]}")
            time.sleep(0.05)
        # Warm-up: 1 s of traffic not measured.
        with tempfile.NamedTemporaryFile(suffix=".json") as tf:
            subprocess.run([sys.executable, __file__, "--send", str(port), "--n", str(int(rate)), "--rate", str(rate),
                            "--out", tf.name], check=True)
        time.sleep(0.5)
        with sub.lock:
            sub.recv.clear()
        n = int(seconds * rate)
        c0 = cpu_seconds(p.pid)
        with tempfile.NamedTemporaryFile(suffix=".json") as tf:
            subprocess.run([sys.executable, __file__, "--send", str(port), "--n", str(n), "--rate", str(rate),
                            "--out", tf.name], check=True)
            sent = json.loads(pathlib.Path(tf.name).read_text())
        c1 = cpu_seconds(p.pid)
        time.sleep(1.0)
        with sub.lock:
            recv = dict(sub.recv)
    finally:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
        node.destroy_subscription(sub.sub)
    lat = np.array([(recv[k] - sent[k]) / 1e3 for k in range(n) if k in recv])
    span = (sent[-1] - sent[0]) / 1e9
    return {
        "bridge": kind, "sent": n, "received": len(lat), "lost": n - len(lat),
        "p50_us": float(np.percentile(lat, 50)) if len(lat) else float("nan"),
        "p99_us": float(np.percentile(lat, 99)) if len(lat) else float("nan"),
        "max_us": float(lat.max()) if len(lat) else float("nan"),
        "send_rate_hz": n / span if span > 0 else float("nan"),
        "cpu_percent": 100.0 * (c1 - c0) / span if span > 0 else float("nan"),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--parse-repeat", type=int, default=5)
    ap.add_argument("--skip-parse", action="store_true")
    ap.add_argument("--send", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--n", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.send:
        sender(args.send, args.n, args.rate, args.out)
        return

    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    r = subprocess.run(["cargo", "build", "--release", "--quiet", "--workspace", "--all-targets"], cwd=REPO)
    if r.returncode != 0:
        sys.exit("cargo build --release -p morphwing failed")
    morphwing = target / "release" / "morphwing"

    parse = None
    if not args.skip_parse:
        out = subprocess.run([sys.executable, str(REPO / "tests/bench/mavlink/bench_parse.py"), "--repeat",
                              str(args.parse_repeat)], capture_output=True, text=True)
        if out.returncode != 0:
            sys.exit(f"bench_parse.py failed:\n{out.stderr[-3000:]}")
        parse = json.loads(out.stdout[out.stdout.index("{"):])

    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    domain = int(os.environ.get("ROS_DOMAIN_ID", "78"))
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("bridge_bench_sub", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    t = threading.Thread(target=ex.spin, daemon=True)
    t.start()
    results = []
    try:
        for _ in range(args.rounds):
            for kind in ("morphwing", "pymavlink"):
                res = run_one(kind, node, morphwing, args.seconds, args.rate, domain)
                print(json.dumps(res), flush=True)
                results.append(res)
    finally:
        ex.shutdown(timeout_sec=2)
        node.destroy_node()
        rclpy.shutdown(context=ctx)

    model = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")),
                 platform.machine())
    print()
    print(f"machine: {model}, {os.cpu_count()} cores, load {' '.join(f'{x:.2f}' for x in os.getloadavg())}, "
          f"Python {platform.python_version()}")
    if parse:
        print(f"parse+convert+CDR, one core ({parse['input']}, {parse['morphwing_frames']} frames): "
              f"morphwing {parse['morphwing_parse_convert_cdr_frames_per_s']:,} frames/s, pymavlink parse only "
              f"{parse['pymavlink_parse_frames_per_s']:,} frames/s, ratio {parse['ratio']}x")
    print(f"end to end UDP -> bridge -> rclpy subscriber, ATTITUDE+HIGHRES_IMU at {args.rate:.0f} Hz, "
          f"{args.seconds:.0f} s per round:")
    print(f"{'bridge':<11}{'round':>6}{'recv/sent':>14}{'p50 us':>9}{'p99 us':>9}{'max us':>10}{'CPU %':>8}")
    for i, r in enumerate(results):
        print(f"{r['bridge']:<11}{i // 2 + 1:>6}{r['received']:>8}/{r['sent']:<5}{r['p50_us']:>9.0f}"
              f"{r['p99_us']:>9.0f}{r['max_us']:>10.0f}{r['cpu_percent']:>8.1f}")
    for i in range(0, len(results), 2):
        a, b = results[i], results[i + 1]
        print(f"round {i // 2 + 1}: pymavlink/morphwing p50 {b['p50_us'] / a['p50_us']:.2f}x, "
              f"p99 {b['p99_us'] / a['p99_us']:.2f}x, CPU {b['cpu_percent'] / a['cpu_percent']:.2f}x")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""An rclpy process publishing sensor_msgs/Imu at a fixed rate, each message carrying its
sequence number in header.frame_id ("seq=<n>") and its send time in header.stamp, for the
recorder's rate and crash tests (and the recorder benchmark).

    imu_publisher.py TOPIC RATE_HZ COUNT [--best-effort] [--wait-subscribers N] [--payload-z G]

Prints `matched` once the subscribers are matched, then `sent <count> <seconds>` at the end,
and a line `t <seq> <unix ns>` every 100 messages (for the crash test's clock)."""

from __future__ import annotations

import argparse
import sys
import time


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("topic")
    ap.add_argument("rate", type=float)
    ap.add_argument("count", type=int)
    ap.add_argument("--best-effort", action="store_true")
    ap.add_argument("--wait-subscribers", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--depth", type=int, default=10000)
    a = ap.parse_args()

    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import Imu

    rclpy.init()
    node = rclpy.create_node("imu_publisher")
    qos = QoSProfile(
        depth=a.depth,
        history=HistoryPolicy.KEEP_LAST,
        reliability=ReliabilityPolicy.BEST_EFFORT if a.best_effort else ReliabilityPolicy.RELIABLE,
    )
    pub = node.create_publisher(Imu, a.topic, qos)
    deadline = time.monotonic() + a.timeout
    while pub.get_subscription_count() < a.wait_subscribers:
        if time.monotonic() > deadline:
            print(f"no subscriber on {a.topic} after {a.timeout} s", file=sys.stderr, flush=True)
            return 2
        time.sleep(0.01)
    print("matched", flush=True)
    m = Imu()
    m.orientation.w = 1.0
    m.linear_acceleration.z = 9.80665
    period = 1.0 / a.rate if a.rate > 0 else 0.0
    t_start = time.perf_counter()
    for i in range(a.count):
        if period:
            due = t_start + i * period
            while True:
                now = time.perf_counter()
                if now >= due:
                    break
                if due - now > 0.002:
                    time.sleep(due - now - 0.001)
        ns = time.time_ns()
        m.header.stamp.sec = ns // 1_000_000_000
        m.header.stamp.nanosec = ns % 1_000_000_000
        m.header.frame_id = f"seq={i}"
        pub.publish(m)
        if i % 100 == 0:
            print(f"t {i} {ns}", flush=True)
    elapsed = time.perf_counter() - t_start
    print(f"sent {a.count} {elapsed:.6f}", flush=True)
    # Keep the writer alive until reliable delivery is done.
    time.sleep(1.0)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

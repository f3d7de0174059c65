"""The baseline for the player benchmark: what a user would script without `morphwing play`
(and what `ros2 bag play` does at its core): read the bag with `rosbags`, publish every message
as serialized bytes with an rclpy publisher of the recorded type and QoS, paced by log time
with a sleep until each message's instant (rosbag2's player sleeps on a condition variable the
same way).

    python3 baseline_player.py BAG --rate R [--wait-for-subscribers N] [--stats OUT.json]
"""

from __future__ import annotations

import argparse
import importlib
import json
import time


def msg_class(type_name: str):
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    ap.add_argument("--rate", type=float, default=1.0)
    ap.add_argument("--wait-for-subscribers", type=int, default=0)
    ap.add_argument("--stats")
    a = ap.parse_args()

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosbags.rosbag2 import Reader

    rclpy.init()
    node = rclpy.create_node("baseline_player")
    pubs = {}
    with Reader(a.bag) as reader:
        for c in reader.connections:
            q = QoSProfile(depth=10)
            for p in c.ext.offered_qos_profiles:
                if p.reliability.value == 2:  # best effort
                    q.reliability = ReliabilityPolicy.BEST_EFFORT
            pubs[c.id] = node.create_publisher(msg_class(c.msgtype), c.topic, q)
        while sum(p.get_subscription_count() for p in pubs.values()) < a.wait_for_subscribers:
            time.sleep(0.02)
        late = []
        t0_bag = None
        t0_wall = None
        n = 0
        start = time.monotonic()
        for conn, log_time, raw in reader.messages():
            if t0_bag is None:
                t0_bag, t0_wall = log_time, time.monotonic()
            target = t0_wall + (log_time - t0_bag) / 1e9 / a.rate
            d = target - time.monotonic()
            if d > 0:
                time.sleep(d)
            late.append(max(0.0, time.monotonic() - target))
            pubs[conn.id].publish(bytes(raw))
            n += 1
        wall = time.monotonic() - start
    time.sleep(0.5)
    if a.stats:
        late.sort()
        json.dump({"total": n, "wall_s": wall,
                   "lateness_p50_s": late[len(late) // 2] if late else 0,
                   "lateness_p99_s": late[int(len(late) * 0.99)] if late else 0,
                   "lateness_max_s": late[-1] if late else 0}, open(a.stats, "w"))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

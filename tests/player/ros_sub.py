"""An rclpy subscriber in a process of its own, for the player tests and benchmark.

    python3 ros_sub.py SPEC.json OUT.json

SPEC: {"topics": [{"name", "type", "reliability", "durability", "depth"}], "expect": N or null,
       "timeout": s, "idle_exit": s, "use_sim_time": bool, "clock_samples": bool}

Subscribes raw (the serialized bytes as received) with the message info, prints READY once the
subscriptions exist, and writes OUT when `expect` messages arrived, when nothing arrived for
`idle_exit` seconds after the first message, or at `timeout`. Each message is recorded with the
DDS reception time (rmw received_timestamp), the time the callback ran (monotonic), and the
source timestamp. With use_sim_time, the node's ROS time is sampled every 10 ms as well.
"""

from __future__ import annotations

import importlib
import json
import sys
import threading
import time


def msg_class(type_name: str):
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def main() -> int:
    spec = json.load(open(sys.argv[1]))
    out_path = sys.argv[2]
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node(
        spec.get("node_name", "player_test_sub"),
        parameter_overrides=[Parameter("use_sim_time", value=bool(spec.get("use_sim_time")))],
    )
    got = []
    lock = threading.Lock()
    first = [None]
    last = [None]

    def make_cb(topic):
        def cb(msg, info):
            mono = time.monotonic_ns()
            with lock:
                got.append(
                    [
                        topic,
                        bytes(msg).hex(),
                        info["received_timestamp"],
                        info["source_timestamp"],
                        mono,
                    ]
                )
                if first[0] is None:
                    first[0] = mono
                last[0] = mono

        return cb

    subs = []
    for t in spec["topics"]:
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=int(t.get("depth", 1000)),
            reliability=ReliabilityPolicy.BEST_EFFORT
            if t.get("reliability") == "best_effort"
            else ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL
            if t.get("durability") == "transient_local"
            else DurabilityPolicy.VOLATILE,
        )
        subs.append(
            node.create_subscription(
                msg_class(t["type"]), t["name"], make_cb(t["name"]), qos, raw=True
            )
        )
    clock_samples = []
    if spec.get("clock_samples"):
        def sample():
            clock_samples.append([time.monotonic_ns(), node.get_clock().now().nanoseconds])

        node.create_timer(0.01, sample, clock=rclpy.clock.Clock(clock_type=rclpy.clock.ClockType.STEADY_TIME))
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    print("READY", flush=True)
    expect = spec.get("expect")
    deadline = time.monotonic() + float(spec.get("timeout", 60))
    idle = float(spec.get("idle_exit", 3.0))
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
        with lock:
            n = len(got)
            lst = last[0]
        if expect is not None and n >= expect:
            # Anything more (duplicates) within a short grace period is recorded too.
            end = time.monotonic() + 0.3
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            break
        if lst is not None and (time.monotonic_ns() - lst) / 1e9 > idle:
            break
    with lock:
        json.dump({"messages": got, "clock": clock_samples}, open(out_path, "w"))
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())

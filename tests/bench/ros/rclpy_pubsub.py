"""rclpy twin of nodes/ros/examples/pubsub_bench.rs: the same messages, QoS and measurement.

    python3 rclpy_pubsub.py sub TOPIC
    python3 rclpy_pubsub.py pub TOPIC RATE_HZ COUNT     # RATE_HZ 0 = flat out
"""

import json
import math
import sys
import threading
import time

import rclpy
from builtin_interfaces.msg import Time
from morphwing_msgs.msg import UnitState, WingDeploymentState
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                 reliability=ReliabilityPolicy.RELIABLE)


def message():
    m = WingDeploymentState(phase=WingDeploymentState.DEPLOYING, morphing_segment_length=0.6,
                            semi_span=1.0, span_ratio=1.6, model="coupled")
    m.units = [UnitState(index=i, theta=0.5, theta_rate=-3.0, rib_spacing=0.1,
                         lock_time=math.nan, lock_kinetic_energy=math.nan) for i in range(1, 6)]
    return m


def main():
    mode, topic = sys.argv[1], sys.argv[2]
    rclpy.init()
    node = rclpy.create_node(f"rclpy_bench_{mode}")
    if mode == "sub":
        lat = []
        state = {"first": None, "last": None, "sent": 0}
        done = threading.Event()

        def cb(m):
            now = time.time_ns()
            if m.model == "END":
                state["sent"] = m.header.stamp.nanosec
                done.set()
                return
            if state["first"] is None:
                state["first"] = time.monotonic()
            state["last"] = time.monotonic()
            lat.append((now - (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec)) / 1e3)

        node.create_subscription(WingDeploymentState, topic, cb, QOS)
        ex = SingleThreadedExecutor()
        ex.add_node(node)
        print("READY", flush=True)
        while not done.is_set():
            ex.spin_once(timeout_sec=0.1)
        lat.sort()
        q = lambda p: lat[round((len(lat) - 1) * p)] if lat else float("nan")
        secs = (state["last"] - state["first"]) if lat else 0
        print(json.dumps({"received": len(lat), "sent": state["sent"], "p50_us": q(0.5),
                          "p99_us": q(0.99), "max_us": q(1.0),
                          "rate_hz": (len(lat) - 1) / secs if secs > 0 else 0}), flush=True)
    else:
        rate, count = float(sys.argv[3]), int(sys.argv[4])
        pub = node.create_publisher(WingDeploymentState, topic, QOS)
        deadline = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.5)
        m = message()
        start = time.monotonic()
        for i in range(count):
            if rate > 0:
                due = start + i / rate
                while True:
                    now = time.monotonic()
                    if now >= due:
                        break
                    if due - now > 0.0015:
                        time.sleep(due - now - 0.001)
            m.time_since_release = i * 1e-3
            ns = time.time_ns()
            m.header.stamp = Time(sec=ns // 10**9, nanosec=ns % 10**9)
            pub.publish(m)
        elapsed = time.monotonic() - start
        end = message()
        end.model = "END"
        end.header.stamp = Time(sec=0, nanosec=count)
        time.sleep(0.3)
        pub.publish(end)
        print(json.dumps({"sent": count, "send_rate_hz": count / elapsed}), flush=True)
        time.sleep(2)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()

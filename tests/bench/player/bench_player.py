"""Benchmark of `morphwing play` against a Python replay (rosbags reader + rclpy publisher, see
baseline_player.py), side by side in one run, seen by the same rclpy subscriber in another
process (DDS reception times):

1. timing accuracy at 1 kHz: p50 / p99 / max of |received interval - recorded interval|;
2. the highest rate that keeps up: a 1 kHz bag played at increasing --rate until messages are
   dropped or the p99 lateness (reception time against the ideal schedule started at the first
   message) exceeds LATE_LIMIT_S.

    . tests/setup-env.sh && python3 tests/bench/player/bench_player.py [--quick]

Not a test: it prints the figures and the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import subprocess
import sys
import tempfile

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "tests" / "player"))

from conftest import built, claim_domain  # noqa: E402
from player_helpers import Subscriber, rate_bag  # noqa: E402

#: A replay keeps up while its p99 lateness stays within this: 1 ms, the issue's accuracy bar.
LATE_LIMIT_S = 1e-3
RATES = [1, 2, 5, 10, 20, 50, 100, 200]


def run_one(kind, morphwing, bag, rate, tmp, n, topic="/rate/chatter"):
    sub = Subscriber(tmp, [{"name": topic, "type": "std_msgs/msg/String", "depth": 100000}],
                     expect=n, timeout=120, idle_exit=5, env=dict(os.environ), name=f"{kind}{rate}")
    stats = tmp / f"{kind}-{rate}.json"
    if kind == "morphwing":
        cmd = [str(morphwing), "play", str(bag), "--rate", str(rate), "--wait-for-subscribers", "1",
               "--disable-keyboard-controls", "--stats", str(stats)]
    else:
        cmd = [sys.executable, str(pathlib.Path(__file__).parent / "baseline_player.py"), str(bag),
               "--rate", str(rate), "--wait-for-subscribers", "1", "--stats", str(stats)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    res = sub.result()
    if p.returncode != 0:
        print(p.stderr[-2000:])
    msgs = sorted(res["messages"], key=lambda m: m[2])
    return msgs, json.loads(stats.read_text()) if stats.exists() else {}


def timing(msgs, rec):
    t = np.array([m[2] for m in msgs], dtype=np.int64)
    r = np.array([x[0] for x in rec], dtype=np.int64)[: len(t)]
    err = np.abs(np.diff(t) - np.diff(r)) / 1e9
    return np.percentile(err, 50), np.percentile(err, 99), err.max(), (t[-1] - t[0]) / (r[-1] - r[0])


def lateness(msgs, rec, rate):
    t = np.array([m[2] for m in msgs], dtype=np.int64)
    r = np.array([x[0] for x in rec], dtype=np.int64)[: len(t)]
    ideal = t[0] + (r - r[0]) / rate
    late = (t - ideal) / 1e9
    return np.percentile(late, 99)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    os.environ["ROS_DOMAIN_ID"] = str(claim_domain())
    morphwing = built("morphwing", bin="morphwing")
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench_player_"))
    secs = 2.0 if a.quick else 5.0
    rec = rate_bag(tmp / "khz", 1000, secs)
    n = len(rec)
    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs ({cpu}), load {os.getloadavg()[0]:.1f}, "
          f"Linux {platform.release()}")
    print(f"\n1. Timing at 1 kHz ({n} std_msgs/String, {secs:.0f} s), |interval error| at the subscriber:")
    res = {}
    for kind in ["morphwing", "baseline"]:
        msgs, st = run_one(kind, morphwing, tmp / "khz", 1, tmp, n)
        p50, p99, mx, ratio = timing(msgs, rec)
        res[kind] = (p50, p99, mx)
        print(f"  {kind:10s} received {len(msgs)}/{n}; p50 {p50*1e6:7.1f} us  p99 {p99*1e6:8.1f} us  "
              f"max {mx*1e6:8.1f} us; duration ratio {ratio:.6f}")
    m, b = res["morphwing"], res["baseline"]
    print(f"  ratio baseline/morphwing: p50 {b[0]/max(m[0],1e-9):.1f}x, p99 {b[1]/max(m[1],1e-9):.1f}x, "
          f"max {b[2]/max(m[2],1e-9):.1f}x")

    print(f"\n2. Highest rate that keeps up (1 kHz bag; all received and p99 lateness <= {LATE_LIMIT_S*1e3:.0f} ms):")
    rec2 = rate_bag(tmp / "khz2", 1000, 2.0 if a.quick else 4.0)
    n2 = len(rec2)
    best = {}
    for kind in ["morphwing", "baseline"]:
        best[kind] = 0
        for rate in RATES:
            msgs, st = run_one(kind, morphwing, tmp / "khz2", rate, tmp, n2)
            late = lateness(msgs, rec2, rate) if msgs else float("inf")
            ok = len(msgs) == n2 and late <= LATE_LIMIT_S
            print(f"  {kind:10s} rate {rate:4d} ({1000*rate:7d} msg/s): received {len(msgs):6d}/{n2}, "
                  f"p99 lateness {late*1e3:9.3f} ms {'ok' if ok else 'BEHIND'}")
            if not ok:
                break
            best[kind] = rate
    print(f"  highest rate kept: morphwing {best['morphwing']} ({best['morphwing']*1000} msg/s), "
          f"baseline {best['baseline']} ({best['baseline']*1000} msg/s); ratio "
          f"{best['morphwing']/max(best['baseline'],1):.1f}x")


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Report benchmark (not part of the pass/fail suite).

Generates a bag of >= 1 GB of sensor_msgs/Imu (real CDR: rclpy's serialization of an Imu,
stamp and linear_acceleration.z varied per message, 768 KiB uncompressed chunks as rosbag2's
MCAP default) and measures, on the same file in one run:

1. `morphwing report BAG --json` (release build): wall time, MB/s of file, messages/s, peak RSS;
2. a Python script doing the same load-factor scan with `mcap` + `mcap-ros2-support`
   (decode every Imu, n = linear_acceleration.z / g0, max/min with their times): the same
   figures.

It checks that both found the same n_max / n_min, and prints a table with the ratios.

Run (from the repository root):
    . tests/setup-env.sh && python3 tests/bench/report/bench_report.py [--size-gb 1.05] [--workdir DIR] [--keep]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
G0 = 9.80665
T0 = 1_760_000_000_000_000_000


def morphwing() -> Path:
    r = subprocess.run(["cargo", "build", "--release", "--workspace", "--all-targets"], cwd=REPO,
                       capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("cargo build --release -p morphwing failed:\n" + r.stderr[-3000:])
    exe = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "release" / "morphwing"
    if not exe.is_file():
        sys.exit(f"{exe} not found")
    return exe


def imu_template() -> tuple[bytes, int, int]:
    """rclpy's CDR of an Imu with frame_id base_link; offsets of the stamp and of z."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Imu

    m = Imu()
    m.header.frame_id = "base_link"
    m.orientation.w = 1.0
    marker = 12345.678
    m.linear_acceleration.z = marker
    data = serialize_message(m)
    z_off = data.index(struct.pack("<d", marker))
    return bytes(data), 4, z_off


def schema_text() -> str:
    sys.path.insert(0, str(REPO / "tests" / "recorder"))
    from rec_helpers import rosbag2_schema

    return rosbag2_schema("sensor_msgs/msg/Imu")


def generate(path: Path, size: int) -> tuple[int, float, float]:
    """Writes the bag; returns (messages, n_max, n_min) of what was written."""
    from mcap.writer import CompressionType, Writer

    tmpl, st_off, z_off = imu_template()
    buf = bytearray(tmpl)
    count = size // (len(tmpl) + 31) + 1  # + message record overhead
    n_max, n_min = -math.inf, math.inf
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE, chunk_size=768 * 1024)
        w.start(profile="ros2", library="bench_report.py")
        sid = w.register_schema("sensor_msgs/msg/Imu", "ros2msg", schema_text().encode())
        cid = w.register_channel("/uav/imu/data", "cdr", sid, {"offered_qos_profiles": "[]"})
        for i in range(count):
            t = T0 + i * 1_000_000  # 1 kHz
            n = 1.0 + 1.5 * math.sin(i * 1e-4) + 0.2 * math.sin(i * 0.37)
            n_max, n_min = max(n_max, n), min(n_min, n)
            struct.pack_into("<iI", buf, st_off, t // 1_000_000_000, t % 1_000_000_000)
            struct.pack_into("<d", buf, z_off, n * G0)
            w.add_message(cid, log_time=t, data=bytes(buf), publish_time=t)
        w.finish()
    return count, n_max, n_min


PY_SCAN = r'''
import sys, json, time
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
G0 = 9.80665
t0 = time.perf_counter()
n = 0
best = None
worst = None
with open(sys.argv[1], "rb") as fh:
    r = make_reader(fh, decoder_factories=[DecoderFactory()])
    for sc, ch, msg, m in r.iter_decoded_messages(topics=["/uav/imu/data"]):
        if m.linear_acceleration_covariance[0] == -1.0:
            continue
        v = m.linear_acceleration.z / G0
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        if best is None or v > best[0]:
            best = (v, t)
        if worst is None or v < worst[0]:
            worst = (v, t)
        n += 1
print(json.dumps({"samples": n, "n_max": best[0], "n_min": worst[0], "t_n_max": best[1], "t_n_min": worst[1],
                  "seconds": time.perf_counter() - t0}))
'''


def run_measured(cmd: list[str]) -> tuple[str, float, int]:
    """Runs cmd; returns (stdout, wall seconds, peak RSS in KiB of that process)."""
    t0 = time.perf_counter()
    # stderr to a file: read after stdout, a pipe would fill up with the event log and block.
    with tempfile.TemporaryFile() as errf:
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=errf)
        out = p.stdout.read()
        _, status, ru = os.wait4(p.pid, 0)
        errf.seek(0)
        err = errf.read()
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        sys.exit(f"{cmd[0]} failed: {err.decode()[-3000:]}")
    return out.decode(), wall, ru.ru_maxrss


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size-gb", type=float, default=1.05)
    ap.add_argument("--workdir", type=Path)
    ap.add_argument("--keep", action="store_true")
    a = ap.parse_args()
    exe = morphwing()
    work = a.workdir or Path(tempfile.mkdtemp(prefix="bench_report_"))
    work.mkdir(parents=True, exist_ok=True)
    bag = work / "big_imu.mcap"
    t = time.perf_counter()
    count, n_max, n_min = generate(bag, int(a.size_gb * 1e9))
    size = bag.stat().st_size
    print(f"generated {bag}: {size / 1e9:.3f} GB, {count} Imu messages in {time.perf_counter() - t:.1f} s", flush=True)
    subprocess.run(["cat", str(bag)], stdout=subprocess.DEVNULL)  # warm the page cache for both

    out, wall_rs, rss_rs = run_measured([str(exe), "report", str(bag), "--json", "--no-progress"])
    ours = json.loads(out)
    script = work / "scan.py"
    script.write_text(PY_SCAN)
    out, wall_py, rss_py = run_measured([sys.executable, str(script), str(bag)])
    py = json.loads(out)

    assert ours["samples"] == count == py["samples"], (ours["samples"], count, py["samples"])
    assert abs(ours["n_max"] - py["n_max"]) < 1e-12 and abs(ours["n_min"] - py["n_min"]) < 1e-12
    assert abs(ours["n_max"] - n_max) < 1e-9 and abs(ours["n_min"] - n_min) < 1e-9

    print()
    print(f"machine: {cpu_model()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}, "
          f"Linux {platform.release()}, Python {platform.python_version()}")
    print(f"bag: {size / 1e9:.3f} GB, {count} Imu messages ({size / count:.0f} B each with framing)")
    print()
    print("| scan | wall [s] | MB/s of file | msg/s | peak RSS [MiB] | time ratio |")
    print("|---|---|---|---|---|---|")
    for name, wall, rss in [("morphwing report --json", wall_rs, rss_rs),
                            ("Python mcap + mcap-ros2-support", wall_py, rss_py)]:
        print(f"| {name} | {wall:.2f} | {size / 1e6 / wall:,.0f} | {count / wall:,.0f} | {rss / 1024:.1f} | "
              f"{wall / wall_rs:.1f} |")
    if not a.keep and not a.workdir:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

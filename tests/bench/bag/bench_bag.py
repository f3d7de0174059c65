#!/usr/bin/env python3
"""Bag benchmarks (not part of the pass/fail suite).

1. Writer throughput, messages/s and MB/s of payload, for Imu-sized (a real sensor_msgs/Imu CDR,
   324 B) and 64 KiB messages: morphwing_bag (release `bagtool bench-write`: with the default
   fdatasync at every flush, without it, and with zstd) versus the Python `mcap` writer and the
   `rosbags` rosbag2 writer, on the same payload, in one run.
2. Reading a generated bag of >= 1 GB (Imu-sized messages): morphwing_bag's streaming reader
   (`bagtool bench-read`) versus a Python `mcap` reader loop: MB/s and peak RSS.

Run (from the repository root):
    . tests/setup-env.sh && python3 tests/bench/bag/bench_bag.py [--quick] [--workdir DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
IMU_SIZE = 324
BIG_SIZE = 64 * 1024


def bagtool() -> Path:
    r = subprocess.run(["cargo", "build", "--release", "--workspace", "--all-targets"], cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit("cargo build --release -p morphwing_bag --examples failed:\n" + r.stderr[-3000:])
    exe = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "release" / "examples" / "bagtool"
    if not exe.is_file():
        sys.exit(f"{exe} not found")
    return exe


def payload(size: int) -> bytes:
    # Same bytes as bagtool bench-write uses: (i * 31 % 251).
    return bytes((i * 31 % 251) for i in range(size))


def py_mcap_write(path: Path, count: int, data: bytes) -> float:
    from mcap.writer import CompressionType, Writer

    t0 = time.perf_counter()
    with open(path, "wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE, chunk_size=768 * 1024)
        w.start(profile="ros2", library="python-mcap")
        sid = w.register_schema("std_msgs/msg/ByteMultiArray", "ros2msg", b"byte[] data\n")
        cid = w.register_channel("/bench", "cdr", sid, {})
        base = time.time_ns()
        for i in range(count):
            t = base + i * 1000
            w.add_message(cid, log_time=t, publish_time=t, data=data, sequence=0)
        w.finish()
    return time.perf_counter() - t0


def rosbags_write(path: Path, count: int, data: bytes) -> float:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    t0 = time.perf_counter()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/bench", "std_msgs/msg/ByteMultiArray", typestore=store)
        base = time.time_ns()
        for i in range(count):
            w.write(c, base + i * 1000, data)
    return time.perf_counter() - t0


def ours_write(exe: Path, out: Path, count: int, size: int, *extra) -> dict:
    r = subprocess.run([str(exe), "bench-write", "--out", str(out), "--count", str(count), "--size", str(size), *extra], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(r.stderr)
    return json.loads(r.stdout)


PY_READ = r"""
import sys, time, resource, json
from mcap.reader import make_reader
t0 = time.perf_counter(); n = 0; b = 0
with open(sys.argv[1], "rb") as fh:
    for schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
        n += 1; b += len(message.data)
dt = time.perf_counter() - t0
print(json.dumps({"messages": n, "seconds": dt, "mb_per_s": b / dt / 1e6, "msgs_per_s": n / dt,
                  "peak_rss_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller sizes (smoke run)")
    ap.add_argument("--workdir", type=Path, default=None)
    ap.add_argument("--skip-read", action="store_true")
    a = ap.parse_args()
    exe = bagtool()
    work = Path(a.workdir or tempfile.mkdtemp(prefix="bagbench-"))
    work.mkdir(parents=True, exist_ok=True)
    print(f"machine: {platform.node()} {platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}")
    print(f"work dir: {work}\n")
    rows = []
    for label, size, count in [("Imu-sized 324 B", IMU_SIZE, 50_000 if a.quick else 300_000), ("64 KiB", BIG_SIZE, 500 if a.quick else 3000)]:
        data = payload(size)
        mb = count * size / 1e6
        res = {}
        for name, extra in [("morphwing_bag", ()), ("morphwing_bag no fsync", ("--no-sync",)), ("morphwing_bag zstd", ("--compression", "zstd"))]:
            d = work / f"ours_{size}_{len(res)}"
            shutil.rmtree(d, ignore_errors=True)
            o = ours_write(exe, d, count, size, *extra)
            res[name] = (o["seconds"], o)
            shutil.rmtree(d, ignore_errors=True)
        p = work / f"py_{size}.mcap"
        res["python mcap writer"] = (py_mcap_write(p, count, data), None)
        p.unlink()
        d = work / f"rosbags_{size}"
        shutil.rmtree(d, ignore_errors=True)
        res["rosbags writer"] = (rosbags_write(d, count, data), None)
        shutil.rmtree(d, ignore_errors=True)
        base = res["morphwing_bag"][0]
        for name, (sec, o) in res.items():
            extra = ""
            if o and o.get("syncs"):
                extra = f"  ({o['syncs']} fdatasync, {o['sync_seconds'] * 1e3:.1f} ms total)"
            rows.append((label, name, count / sec, mb / sec, sec / base, extra))
    print("Writer throughput (payload MB/s; 'x slower' = time relative to morphwing_bag default, same run)")
    print(f"{'messages':<17} {'writer':<24} {'msg/s':>12} {'MB/s':>9} {'time ratio':>11}")
    for label, name, mps, mbs, ratio, extra in rows:
        print(f"{label:<17} {name:<24} {mps:>12,.0f} {mbs:>9.1f} {ratio:>10.2f}x{extra}")

    if a.skip_read:
        return
    print("\nReading a generated bag")
    target_gb = 0.1 if a.quick else 1.07
    count = int(target_gb * 1e9 / IMU_SIZE)
    d = work / "big"
    shutil.rmtree(d, ignore_errors=True)
    o = ours_write(exe, d, count, IMU_SIZE, "--no-sync")
    f = d / "big_0.mcap"
    size = f.stat().st_size
    print(f"bag: {count:,} Imu-sized messages, {size / 1e9:.2f} GB file (written at {o['mb_per_s']:.0f} MB/s)")
    subprocess.run(["sh", "-c", f"cat {f} > /dev/null"])  # same page-cache state for both readers
    r = subprocess.run([str(exe), "bench-read", str(d)], capture_output=True, text=True)
    ours = json.loads(r.stdout)
    r = subprocess.run([sys.executable, "-c", PY_READ, str(f)], capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(r.stderr)
    py = json.loads(r.stdout)
    print(f"{'reader':<24} {'msg/s':>12} {'payload MB/s':>13} {'file MB/s':>10} {'peak RSS MiB':>13} {'time ratio':>11}")
    for name, x in [("morphwing_bag", ours), ("python mcap reader", py)]:
        print(
            f"{name:<24} {x['msgs_per_s']:>12,.0f} {x['mb_per_s']:>13.1f} {size / x['seconds'] / 1e6:>10.1f} "
            f"{x['peak_rss_kib'] / 1024:>13.1f} {x['seconds'] / ours['seconds']:>10.2f}x"
        )
    assert ours["messages"] == count and py["messages"] == count
    shutil.rmtree(d, ignore_errors=True)
    _ = resource


if __name__ == "__main__":
    main()

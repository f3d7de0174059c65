#!/usr/bin/env python3
"""Benchmark (not a test): two builds of the simulated UAV side by side, in one run.

    . tests/setup-env.sh && python tests/uavsim/bench/bench_uavsim.py --before OLD_uav_sim [--after NEW_uav_sim]
        [--repeat 9] [--live-seconds 20] [--profile default]

`--after` defaults to this checkout's `cargo build --release -p morphwing_uav_sim --examples`
binary. Measured, alternating the two binaries so that machine load hits both alike:

1. batch: `--batch-tlog` of the profile (the whole flight as fast as possible): wall time and the
   child's CPU time, median and best of `--repeat` runs; and whether both write the same bytes;
2. real time: `--url udpout:127.0.0.1:PORT --start immediately` at `--speedup 1` for
   `--live-seconds` (at `--live-speedup`, default 1) after a 2 s warm-up, a UDP socket draining what arrives: the process's CPU
   time (utime + stime from /proc) per wall second, and the frames received.

Both processes are pinned to CPU 0 when `taskset` exists. Prints a table and one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import resource
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

REPO = pathlib.Path(__file__).resolve().parents[3]


def pinned(cmd):
    return (["taskset", "-c", "0"] if shutil.which("taskset") else []) + cmd


def build_after() -> pathlib.Path:
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    cmd = ["cargo", "build", "--release", "--workspace", "--all-targets"]
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"`{' '.join(cmd)}` failed:\n{r.stderr[-3000:]}")
    return target / "release" / "examples" / "uav_sim"


def batch_once(binary, profile, out):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(pinned([str(binary), "--batch-tlog", str(out), "--profile", profile]),
                       capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        sys.exit(f"{binary} --batch-tlog failed:\n{r.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def proc_cpu_s(pid):
    fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def live_once(binary, seconds, speedup):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    port = sock.getsockname()[1]
    frames = [0]
    stop = threading.Event()

    def drain():
        while not stop.is_set():
            try:
                sock.recv(65536)
                frames[0] += 1
            except socket.timeout:
                pass

    t = threading.Thread(target=drain, daemon=True)
    t.start()
    p = subprocess.Popen(pinned([str(binary), "--url", f"udpout:127.0.0.1:{port}", "--start", "immediately",
                                 "--speedup", str(speedup)]),
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(2.0)
        c0, f0, t0 = proc_cpu_s(p.pid), frames[0], time.perf_counter()
        time.sleep(seconds)
        c1, f1, t1 = proc_cpu_s(p.pid), frames[0], time.perf_counter()
    finally:
        p.terminate()
        p.wait()
        stop.set()
        t.join()
        sock.close()
    wall = t1 - t0
    return (c1 - c0) / wall, (f1 - f0) / wall


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", required=True, type=pathlib.Path, help="the reference uav_sim binary")
    ap.add_argument("--after", type=pathlib.Path, help="the binary to compare (default: build this checkout)")
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--live-seconds", type=float, default=20.0)
    ap.add_argument("--profile", default="default")
    ap.add_argument("--live-speedup", type=float, default=1.0, help="--speedup of the real-time runs")
    a = ap.parse_args()
    after = a.after or build_after()
    bins = {"before": a.before, "after": after}
    for name, b in bins.items():
        if not pathlib.Path(b).exists():
            sys.exit(f"{name} binary {b} does not exist")
    res = {k: {"batch_wall_s": [], "batch_cpu_s": []} for k in bins}
    with tempfile.TemporaryDirectory() as tmp:
        outs = {k: pathlib.Path(tmp) / f"{k}.tlog" for k in bins}
        for _ in range(a.repeat):
            for k, b in bins.items():
                w, c = batch_once(b, a.profile, outs[k])
                res[k]["batch_wall_s"].append(w)
                res[k]["batch_cpu_s"].append(c)
        identical = outs["before"].read_bytes() == outs["after"].read_bytes()
        tlog_bytes = outs["after"].stat().st_size
    for _ in range(2):
        for k, b in bins.items():
            cpu, rate = live_once(b, a.live_seconds / 2, a.live_speedup)
            res[k].setdefault("live_cpu", []).append(cpu)
            res[k].setdefault("live_frames_per_s", []).append(rate)
    summary = {
        "machine": f"{platform.machine()} {os.cpu_count()} CPUs, {platform.platform()}",
        "load_avg": os.getloadavg(),
        "profile": a.profile,
        "repeat": a.repeat,
        "live_speedup": a.live_speedup,
        "tlog_identical": identical,
        "tlog_bytes": tlog_bytes,
    }
    for k in bins:
        r = res[k]
        summary[k] = {
            "batch_wall_median_s": statistics.median(r["batch_wall_s"]),
            "batch_wall_best_s": min(r["batch_wall_s"]),
            "batch_cpu_median_s": statistics.median(r["batch_cpu_s"]),
            "live_cpu_fraction": statistics.mean(r["live_cpu"]),
            "live_frames_per_s": statistics.mean(r["live_frames_per_s"]),
        }
    b, n = summary["before"], summary["after"]
    summary["ratio_after_over_before"] = {
        "batch_wall_median": n["batch_wall_median_s"] / b["batch_wall_median_s"],
        "batch_cpu_median": n["batch_cpu_median_s"] / b["batch_cpu_median_s"],
        "live_cpu": n["live_cpu_fraction"] / b["live_cpu_fraction"] if b["live_cpu_fraction"] > 0 else None,
    }
    print(f"machine: {summary['machine']}, load {summary['load_avg']}")
    print(f"batch --profile {a.profile}, {a.repeat} runs each, alternating; identical tlogs: {identical}")
    print(f"{'':8} {'batch wall med':>15} {'best':>8} {'batch cpu med':>14} {'live cpu':>9} {'frames/s':>9}")
    for k in bins:
        s = summary[k]
        print(f"{k:8} {s['batch_wall_median_s']:14.3f}s {s['batch_wall_best_s']:7.3f}s "
              f"{s['batch_cpu_median_s']:13.3f}s {100 * s['live_cpu_fraction']:8.2f}% {s['live_frames_per_s']:9.1f}")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

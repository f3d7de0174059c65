#!/usr/bin/env python3
"""Benchmark (not a test): parse + convert + CDR-serialize rate of morphwing_mavlink on one core
versus pymavlink's parse rate, on the same bytes, in one run.

    . tests/setup-env.sh && python tests/bench/mavlink/bench_parse.py [--repeat N] [--tlog FILE]

Input: the frames of ../shared/fixtures/tlog/uavlogviewer_vtol.tlog (ArduPilot SITL QuadPlane,
23894 frames, 41 message types), as one raw byte stream. Both sides are pinned to CPU 0 when
`taskset` exists. morphwing: LinkProcessor (framing, CRC, sequence statistics, MAVROS conversion)
and CDR serialization of every ROS message produced, best of N runs. pymavlink: parse_char over
the same bytes (its C-accelerated-free pure Python parser, as mavutil uses it), best of N runs.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import shutil
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO / "tests"))


def frames_of_tlog(path: pathlib.Path) -> bytes:
    data = path.read_bytes()
    out = bytearray()
    pos = 0
    while pos + 9 < len(data):
        magic, plen = data[pos + 8], data[pos + 9]
        flen = 6 + plen + 2 if magic == 0xFE else 10 + plen + 2 + (13 if data[pos + 10] & 1 else 0)
        out += data[pos + 8: pos + 8 + flen]
        pos += 8 + flen
    return bytes(out)


def pymavlink_rate(stream: bytes, repeat: int) -> tuple[float, int]:
    os.environ["MAVLINK20"] = "1"
    from pymavlink.dialects.v20 import ardupilotmega as m2

    best, n = float("inf"), 0
    for _ in range(repeat):
        mav = m2.MAVLink(None)
        mav.robust_parsing = True
        t0 = time.perf_counter()
        msgs = mav.parse_buffer(stream) or []
        dt = time.perf_counter() - t0
        best, n = min(best, dt), len([m for m in msgs if m.get_type() != "BAD_DATA"])
    return n / best, n


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--tlog", type=pathlib.Path,
                    default=REPO.parent / "shared" / "fixtures" / "tlog" / "uavlogviewer_vtol.tlog")
    args = ap.parse_args()
    if not args.tlog.is_file():
        sys.exit(f"input tlog {args.tlog} missing (../shared/fixtures)")
    tool = os.environ.get("MORPHWING_MAVLINK_TOOL")
    if not tool:
        r = subprocess.run(["cargo", "build", "--release", "--workspace", "--all-targets"], cwd=REPO)
        if r.returncode != 0:
            sys.exit("cargo build of morphwing_mavlink examples failed")
        target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
        tool = str(target / "release" / "examples" / "mavlink_tool")
    stream = frames_of_tlog(args.tlog)
    pin = ["taskset", "-c", "0"] if shutil.which("taskset") else []
    with tempfile.TemporaryDirectory() as d:
        raw = pathlib.Path(d) / "frames.bin"
        raw.write_bytes(stream)
        out = subprocess.run([*pin, tool, "bench", str(raw), "--repeat", str(args.repeat)],
                             capture_output=True, text=True, check=True).stdout
        ours = json.loads(out.strip().splitlines()[-1])
    if pin:
        os.sched_setaffinity(0, {0})
    py_rate, py_n = pymavlink_rate(stream, args.repeat)
    model = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")),
                 platform.machine()) if os.path.exists("/proc/cpuinfo") else platform.machine()
    result = {
        "machine": f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "load_average_1min": round(os.getloadavg()[0], 2),
        "input": str(args.tlog.name), "bytes": len(stream),
        "morphwing_frames": ours["frames"], "morphwing_ros_messages": ours["messages"],
        "morphwing_parse_convert_cdr_frames_per_s": round(ours["frames_per_s"]),
        "pymavlink_frames": py_n, "pymavlink_parse_frames_per_s": round(py_rate),
        "ratio": round(ours["frames_per_s"] / py_rate, 1),
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""Recorder benchmark (not part of the pass/fail suite).

1. Bag-writer throughput (messages/s and MB/s) for Imu-sized and 64 KiB messages, morphwing_bag
   versus the Python `mcap` writer and the `rosbags` writer on the same data, in one run: this
   is tests/bench/bag/bench_bag.py's writer part (`--skip-read`), run from here.
2. The live recorder (`morphwing record`, release) at increasing rates of numbered
   sensor_msgs/Imu from another process until it loses a message: a Rust publisher
   (nodes/recorder/examples/imu_flood.rs, so that the publisher is not the limit), reliable and
   best effort, on a plain topic and on the loads input /uav/imu/data (the live loads monitor
   then evaluates, publishes and records a LoadFactor per message too); plus the rclpy publisher
   of the tests at 10 kHz. Loss = sequence numbers sent but not in the bag; the recorder's own
   drop count is printed too. Prints the highest lossless rate of each series.

Run (from the repository root):
    . tests/setup-env.sh && python3 tests/bench/recorder/bench_recorder.py [--seconds 5] [--skip-writer] [--max-rate 200000]
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target")) / "release"
RATES = [1_000, 2_000, 5_000, 10_000, 20_000, 50_000, 100_000, 200_000]


def build() -> tuple[Path, Path]:
    # The whole workspace, as tests/run-all.sh builds it (a -p build unifies features otherwise
    # and rebuilds shared crates).
    for args in (["--workspace", "--all-targets"],):
        r = subprocess.run(["cargo", "build", "--release", *args], cwd=REPO, capture_output=True, text=True)
        if r.returncode != 0:
            sys.exit(f"cargo build --release {' '.join(args)} failed:\n{r.stderr[-3000:]}")
    return TARGET / "morphwing", TARGET / "examples" / "imu_flood"


def frame_seqs(bag: Path, topic: str) -> list[int]:
    import yaml
    from mcap.reader import make_reader

    md = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    out = []
    for rel in md["relative_file_paths"]:
        with open(bag / rel, "rb") as fh:
            for _, _, msg in make_reader(fh).iter_messages(topics=[topic]):
                d = msg.data
                n = int.from_bytes(d[12:16], "little")
                out.append(int(d[16:16 + n - 1].decode().split("=")[1]))
    return out


def one_run(exe: Path, pub_cmd: list[str], topic: str, work: Path, domain: int) -> dict:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    bag = work / f"run_{domain}_{time.monotonic_ns()}"
    log = open(work / "recorder.log", "a")
    rec = subprocess.Popen([str(exe), "record", "-o", str(bag), "--topics", topic, "--no-report",
                            "--polling-interval", "50"], env=env, stdout=subprocess.PIPE,
                           stderr=log, text=True)
    # The publishers wait for a matched subscriber (the recorder) before they start.
    t_end = time.monotonic() + 60 + 10
    pub = subprocess.Popen(pub_cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    sent = None
    while time.monotonic() < t_end:
        line = pub.stdout.readline()
        if not line:
            break
        if line.startswith("sent "):
            sent = line.split()
            break
    pub.wait(timeout=60)
    time.sleep(1.0)
    rec.send_signal(signal.SIGINT)
    out, _ = rec.communicate(timeout=300)
    log.close()
    if sent is None:
        shutil.rmtree(bag, ignore_errors=True)
        return {"error": f"publisher did not finish: {pub.stderr.read()[-500:]}"}
    count, secs = int(sent[1]), float(sent[2])
    seqs = frame_seqs(bag, topic)
    got = len(set(seqs))
    m = re.search(r"Dropped \(writer queue full\): (\d+)", out)
    rec_drops = int(m.group(1)) if m else 0
    shutil.rmtree(bag, ignore_errors=True)
    return {"sent": count, "rate": count / secs, "got": got, "lost": count - got, "rec_drops": rec_drops,
            "in_order": seqs == sorted(seqs)}


def cpu_model() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor()


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--skip-writer", action="store_true")
    ap.add_argument("--max-rate", type=int, default=200_000)
    ap.add_argument("--domain", type=int, default=201)
    a = ap.parse_args()
    print(f"machine: {cpu_model()}, {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}, Linux {platform.release()}",
          flush=True)
    if not a.skip_writer:
        print("\n## 1. Bag-writer throughput (tests/bench/bag/bench_bag.py --skip-read)\n", flush=True)
        subprocess.run([sys.executable, str(REPO / "tests" / "bench" / "bag" / "bench_bag.py"), "--skip-read"],
                       cwd=REPO, check=False)
    exe, flood = build()
    work = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    print("\n## 2. Live recorder, increasing rates until a message is lost\n", flush=True)
    print("| publisher | QoS | topic | target Hz | achieved Hz | sent | in bag | lost | recorder drops |")
    print("|---|---|---|---|---|---|---|---|---|")
    best: dict[str, float] = {}
    series = [("rust", "reliable", "/bench/imu"), ("rust", "best_effort", "/bench/imu"),
              ("rust", "reliable", "/uav/imu/data")]
    for pub, qos, topic in series:
        key = f"{pub} {qos} {topic}"
        for rate in [r for r in RATES if r <= a.max_rate]:
            cmd = [str(flood), topic, str(rate), str(a.seconds)] + (["--best-effort"] if qos == "best_effort" else [])
            r = one_run(exe, cmd, topic, work, a.domain)
            if "error" in r:
                print(f"| {pub} | {qos} | {topic} | {rate} | error: {r['error']} |", flush=True)
                break
            print(f"| {pub} | {qos} | `{topic}` | {rate:,} | {r['rate']:,.0f} | {r['sent']:,} | {r['got']:,} | "
                  f"{r['lost']:,} | {r['rec_drops']:,} |", flush=True)
            if r["lost"] == 0:
                best[key] = max(best.get(key, 0), r["rate"])
            else:
                break
            if r["rate"] < 0.8 * rate:
                # The publisher (reliable: throttled by the reader) could not go faster.
                break
    py = [sys.executable, str(REPO / "tests" / "recorder" / "imu_publisher.py"), "/bench/imu", "10000",
          str(int(10000 * a.seconds))]
    r = one_run(exe, py, "/bench/imu", work, a.domain)
    if "error" not in r:
        print(f"| rclpy | reliable | `/bench/imu` | 10,000 | {r['rate']:,.0f} | {r['sent']:,} | {r['got']:,} | "
              f"{r['lost']:,} | {r['rec_drops']:,} |", flush=True)
    print("\nHighest lossless rate (achieved, messages/s):")
    for k, v in best.items():
        print(f"  {k}: {v:,.0f}")
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

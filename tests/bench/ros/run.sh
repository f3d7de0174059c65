#!/usr/bin/env bash
# Benchmark of the ROS 2 plumbing (issue 2): publish-to-receive latency (p50, p99) and
# throughput of WingDeploymentState with 5 units between two processes, for a 1 kHz stream and a
# flat-out stream: Rust to Rust over morphwing_ros (ros2-client/RustDDS) and rclpy to rclpy
# (Fast DDS), on this machine in one run. Not part of the test suite.
#
#   tests/bench/ros/run.sh [SECONDS_AT_1KHZ] [FLAT_OUT_COUNT]
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)"
cd "$repo"
secs="${1:-10}"
flat="${2:-20000}"
if [ -z "${MORPHWING_VENV:-}" ]; then . tests/setup-env.sh; fi
cargo build --release --quiet --workspace --all-targets
rust="${CARGO_TARGET_DIR:-$repo/target}/release/examples/pubsub_bench"
py="python3 $repo/tests/bench/ros/rclpy_pubsub.py"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-77}"

run_pair() { # impl rate count
  local impl="$1" rate="$2" count="$3" sub pub
  if [ "$impl" = rust ]; then sub="$rust"; pub="$rust"; else sub="$py"; pub="$py"; fi
  local out; out="$(mktemp)"
  $sub sub /bench_$$ > "$out" &
  local spid=$!
  while ! grep -q READY "$out" 2>/dev/null; do sleep 0.1; done
  local p; p="$($pub pub /bench_$$ "$rate" "$count" | tail -1)"
  wait "$spid"
  echo "$impl $rate $(tail -1 "$out") $p"
  rm -f "$out"
}

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), load $(cut -d' ' -f1-3 /proc/loadavg)"
results="$(mktemp)"
for impl in rust rclpy; do
  run_pair "$impl" 1000 $((secs * 1000)) >> "$results"
  run_pair "$impl" 0 "$flat" >> "$results"
done
python3 - "$results" <<'PY'
import json, sys
rows = {}
for line in open(sys.argv[1]):
    impl, rate, rest = line.split(" ", 2)
    dec = json.JSONDecoder()
    sub, i = dec.raw_decode(rest)
    pub, _ = dec.raw_decode(rest[i:].strip())
    rows[(impl, rate)] = (sub, pub)
print(f"{'stream':<10}{'impl':<7}{'recv/sent':>14}{'p50 us':>10}{'p99 us':>10}{'max us':>10}{'rate Hz':>11}")
for rate, name in (("1000", "1 kHz"), ("0", "flat-out")):
    for impl in ("rust", "rclpy"):
        s, p = rows[(impl, rate)]
        print(f"{name:<10}{impl:<7}{s['received']:>7}/{s['sent']:<6}{s['p50_us']:>10.0f}{s['p99_us']:>10.0f}{s['max_us']:>10.0f}{s['rate_hz']:>11.0f}")
    r, c = rows[("rust", rate)][0], rows[("rclpy", rate)][0]
    print(f"{'':<10}ratio rclpy/rust: p50 {c['p50_us']/r['p50_us']:.2f}, p99 {c['p99_us']/r['p99_us']:.2f}, rate rust/rclpy {r['rate_hz']/c['rate_hz']:.2f}")
PY
rm -f "$results"

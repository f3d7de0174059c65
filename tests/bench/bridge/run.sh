#!/usr/bin/env bash
# Benchmark of the mavlink_bridge node (issue 4), not part of the test suite. In one run:
# parse + convert + CDR rate vs pymavlink (tests/bench/mavlink/bench_parse.py), and end-to-end
# latency UDP -> bridge -> rclpy subscriber at 1 kHz, morphwing vs a pymavlink + rclpy bridge
# (py_bridge.py), with losses and CPU use; prints the table with the ratios.
#
#   tests/bench/bridge/run.sh [--seconds 10] [--rounds 2] [--rate 1000] [--skip-parse]
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)"
cd "$repo"
if [ -z "${MORPHWING_VENV:-}" ]; then . tests/setup-env.sh; fi
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-78}"
exec python3 "$repo/tests/bench/bridge/bench_bridge.py" "$@"

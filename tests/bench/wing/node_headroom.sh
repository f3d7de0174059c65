#!/usr/bin/env bash
# Real-time headroom of the wing_deploy_sim node (issue 3): simulated seconds per wall second
# when computing a 5-unit deployment of each model, and when sampling and publishing its states
# at the node's 1 kHz sampling as fast as possible. Not part of the test suite.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)"
cd "$repo"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-78}"
cargo build --release --quiet --workspace --all-targets
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
"${CARGO_TARGET_DIR:-$repo/target}/release/examples/headroom"

#!/usr/bin/env bash
# Benchmark of the wing deployment library against scipy's solve_ivp, in one run on this machine:
# a 5-unit deployment of each model (paper-chain, nonlinear, coupled) with the same tolerances and
# events. Not part of the test suite.
#
#   tests/bench/wing/run.sh [UNITS]
#
# Builds the crate's `bench` example in release (CARGO_TARGET_DIR is honoured), runs it, then
# times tests/wing/wing_ref.py's solve_ivp implementation and prints a table with the ratios.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../../.." && pwd)"
units="${1:-5}"
cd "$repo"
if [ -z "${MORPHWING_VENV:-}" ]; then
  # shellcheck disable=SC1091
  . tests/setup-env.sh
fi
exe="$(cargo build --release --workspace --all-targets --message-format=json-render-diagnostics \
  | python3 -c 'import json,sys
for l in sys.stdin:
    try: m=json.loads(l)
    except ValueError: continue
    if m.get("reason")=="compiler-artifact" and m.get("target",{}).get("name")=="bench" and "example" in m["target"].get("kind",[]) and m.get("executable") and "/examples/" in m["executable"]: print(m["executable"])')"
if [ -z "$exe" ]; then
  echo "wing bench: cargo did not report the bench example's executable" >&2
  exit 1
fi
out="$(mktemp)"
trap 'rm -f "$out"' EXIT
"$exe" "$units" 2 > "$out"
python3 tests/bench/wing/bench.py "$out" "$units"

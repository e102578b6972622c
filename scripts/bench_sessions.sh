#!/usr/bin/env bash
# Stateless vs session decisions (crates/ego-cli/examples/session_link.rs) against
# `egoactor serve` on the tiny fixture: directly, then through a shaped link
# (scripts/shaped_link.py: 20 Mbit/s, 20 ms each way). Prints the summary lines.
#   scripts/bench_sessions.sh [STEPS]
set -euo pipefail
steps="${1:-30}"
cd "$(dirname "$0")/.."
cargo build --release -p ego-cli --bin egoactor --example session_link
bin="${CARGO_TARGET_DIR:-target}/release"
"$bin/egoactor" serve --model-dir crates/ego-qwen3vl/tests/data/tiny --addr 127.0.0.1:18700 >/dev/null &
serve=$!
python3 scripts/shaped_link.py --listen 127.0.0.1:18701 --upstream 127.0.0.1:18700 \
    --mbit 20 --delay-ms 20 >/dev/null &
proxy=$!
trap 'kill $serve $proxy 2>/dev/null || true' EXIT
sleep 2
echo "direct:"
"$bin/examples/session_link" http://127.0.0.1:18700/v1 tiny "$steps" | tail -1
echo "shaped (20 Mbit/s, 40 ms round trip):"
"$bin/examples/session_link" http://127.0.0.1:18701/v1 tiny "$steps" | tail -1

#!/usr/bin/env bash
# Stateless vs session decisions (crates/ego-cli/examples/session_link.rs) against
# `egoactor serve` on the tiny fixture: directly, then through a shaped link
# (scripts/shaped_link.py: 20 Mbit/s, 20 ms each way), then through a lossy packet link
# (scripts/tun_link.py, as root). Prints the summary lines.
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

# The same through a packet-level link with loss (scripts/tun_link.py, netem's job in user
# space: 20 Mbit/s, 20 ms each way, 0.1 % loss): server and client in network namespaces of
# their own, TCP end to end. Needs root; skipped without it.
if [ "$(id -u)" = 0 ] && ip netns list >/dev/null 2>&1; then
    python3 scripts/tun_link.py --mbit 20 --delay-ms 20 --loss 0.001 > /tmp/tun_link.log 2>&1 &
    link=$!
    trap 'kill $serve $proxy $link 2>/dev/null || true' EXIT
    for _ in $(seq 50); do grep -q ready /tmp/tun_link.log 2>/dev/null && break; sleep 0.1; done
    ip netns exec egolink-b "$bin/egoactor" serve --model-dir crates/ego-qwen3vl/tests/data/tiny \
        --addr 10.77.0.2:18702 >/dev/null &
    served=$!
    trap 'kill $serve $proxy $link $served 2>/dev/null || true' EXIT
    sleep 2
    echo "packet link (20 Mbit/s, 40 ms round trip, 0.1 % loss, TCP end to end):"
    ip netns exec egolink-a "$bin/examples/session_link" http://10.77.0.2:18702/v1 tiny "$steps" | tail -1
    kill $served 2>/dev/null || true
    kill $link && wait $link 2>/dev/null || true
    grep -E "delivered" /tmp/tun_link.log
fi

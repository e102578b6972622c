#!/usr/bin/env bash
# Runs a command (default: the README's test command) inside a network
# namespace of its own: loopback plus a veth pair, so the robot tests' DDS
# discovery multicast stays on this machine. Needs root (ip netns).
#   scripts/test-in-netns.sh                      # cargo test --workspace
#   scripts/test-in-netns.sh cargo test -p ego-g1
set -euo pipefail
ns="egoactor-test-$$"
ip netns add "$ns"
trap 'ip netns del "$ns" 2>/dev/null || true' EXIT
ip -n "$ns" link set lo up
ip -n "$ns" link add egons0 type veth peer name egons1
ip -n "$ns" addr add 10.231.0.1/24 dev egons0
ip -n "$ns" addr add 10.231.0.2/24 dev egons1
ip -n "$ns" link set egons0 up
ip -n "$ns" link set egons1 up
ip -n "$ns" route add 224.0.0.0/4 dev egons0
if [ "$#" -eq 0 ]; then set -- cargo test --workspace; fi
# Build outside (the namespace has no route to the package registry), run inside.
if [ "$1" = cargo ] && [ "${2:-}" = test ]; then "$@" --no-run; fi
ip netns exec "$ns" env CARGO_NET_OFFLINE=true EGO_G1_DDS_NETNS=1 EGO_G1_DDS_INTERFACE=egons0 "$@"

#!/usr/bin/env bash
# Runs a command inside a private network namespace whose loopback carries multicast, so LCM
# (UDP multicast) traffic of tests never leaves this process tree:
#   scripts/netns.sh cargo test
# Inside, LOCOMAN_NETNS=1 is set; tests that need multicast check it (see the netns module of
# tests/support, locoman-test-support).
set -euo pipefail
if [ "${LOCOMAN_NETNS:-}" = "1" ]; then
  exec "$@"
fi
[ "$#" -gt 0 ] || { echo "usage: scripts/netns.sh COMMAND [ARGS...]" >&2; exit 2; }
flag=-rn
[ "$(id -u)" -ne 0 ] || flag=-n
exec unshare "$flag" -- bash -c '
  set -e
  ip link set lo up
  ip link set lo multicast on
  ip route add 224.0.0.0/4 dev lo
  export LOCOMAN_NETNS=1
  exec "$@"' netns "$@"

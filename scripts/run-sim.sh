#!/usr/bin/env bash
# Runs the default MuJoCo scenario headless and writes its report.
# The simulator (sim-bridge, issue 4) and the controller (issue 6) are not available yet: this
# script sets up and builds what exists, then says so.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
cargo build --release --workspace --quiet
echo "run-sim: not yet available — the MuJoCo sim-bridge and the controller are still being built."
echo "         What exists today: scripts/test.sh (every test) and scripts/spy.sh (lcm-spy with the LocoMan types)."
exit 1

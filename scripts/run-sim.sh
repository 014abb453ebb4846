#!/usr/bin/env bash
# Runs the default MuJoCo scenario headless and writes its report.
# The simulator exists; the controller that the default scenario needs does not yet: this
# script sets up and builds what exists, then says so and exits with status 1.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
cargo build --release --workspace --quiet
echo "run-sim: the default scenario (stand up, trot 1 m, turn 90°, stand) needs the whole-body"
echo "         controller, which is not built yet. What exists today:"
echo "           target/release/locoman-sim --help        the simulated robot (MuJoCo, lockstep or realtime)"
echo "           target/release/locoman-sim --snapshot robot.png"
echo "           scripts/test.sh                          every test, including stand-up and watchdog scenarios"
echo "           scripts/spy.sh                           lcm-spy with the LocoMan types"
exit 1

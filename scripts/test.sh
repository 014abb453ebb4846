#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test of the project.
#   scripts/test.sh              everything: formatting, clippy, all tests, the deployment suites
#   scripts/test.sh -- ARGS      extra arguments for `cargo test` (e.g. a test name filter)
# Tests run optimized (the workspace's test profile) inside a private network namespace with
# multicast on loopback (scripts/netns.sh), so LCM traffic never leaves the machine.
# LOCOMAN_SKIP_LINT=1 skips the formatting and clippy checks; LOCOMAN_SKIP_DEPLOY=1 the
# deployment suites (scripts/test-aarch64.sh, scripts/test-deploy.sh), as a filter does.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

extra=()
if [ "${1:-}" = "--" ]; then shift; extra=("$@"); fi

step() { printf '\n[test] %s\n' "$*"; }
start=$(date +%s)

step "set-up"
scripts/setup.sh

if [ "${LOCOMAN_SKIP_LINT:-0}" != "1" ]; then
  step "cargo fmt --check"
  cargo fmt --all -- --check
  step "cargo clippy --all-targets -- -D warnings"
  cargo clippy --workspace --all-targets --quiet -- -D warnings
fi

step "build tests"
cargo test --workspace --no-run --quiet
cargo test --workspace --benches --no-run --quiet

step "run tests (private network namespace)"
CARGO_NET_OFFLINE=true scripts/netns.sh cargo test --workspace --quiet "${extra[@]}"

if [ "${#extra[@]}" -eq 0 ]; then
  # Benchmarks as smoke tests: their equal-work checks and a short run, no timing claims.
  step "benchmark smoke runs (private network namespace)"
  CARGO_NET_OFFLINE=true scripts/netns.sh cargo test --workspace --benches --quiet
fi

if [ "${#extra[@]}" -eq 0 ] && [ "${LOCOMAN_SKIP_DEPLOY:-0}" != "1" ]; then
  # The deployment: the arm64 package's binaries under qemu, and deploy/upgrade/rollback over
  # ssh into an overlay of this machine with the emulator as the robot (root; it says SKIPPED
  # otherwise). Both reuse the builds above; the first run fetches the cross toolchain.
  step "the aarch64 build under qemu (scripts/test-aarch64.sh)"
  scripts/test-aarch64.sh
  step "deploy, upgrade and roll back (scripts/test-deploy.sh --profile test)"
  scripts/test-deploy.sh --profile test
fi

# Tests that need what this machine may lack say so: their SKIPPED lines, shown here (a
# passing test's output is otherwise captured).
step "tests that depend on the machine"
CARGO_NET_OFFLINE=true scripts/netns.sh cargo test -p locoman-mit-can --test socketcan --quiet -- --nocapture 2>&1 | grep -E "SKIPPED|test result" || true

step "all tests passed in $(( $(date +%s) - start )) s"

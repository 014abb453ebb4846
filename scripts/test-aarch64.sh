#!/usr/bin/env bash
# Tests the aarch64 build of the package under qemu (user mode) on this x86_64 machine:
#   1. every packaged binary is an aarch64 executable and answers --help;
#   2. the codec's tests (lcm-codec, locoman-types: encodings, fingerprints, test vectors),
#      cross-compiled and run under qemu;
#   3. a short closed loop over LCM in a private network namespace (scripts/netns.sh): the
#      x86_64 hardware emulator (locoman-emulator: Go1 UDP and a Dynamixel pty in front of
#      MuJoCo), the aarch64 locoman-robot with the emulator's configuration (legs only: see
#      below) and the aarch64
#      locoman-controller holding stance; the aarch64 locoman-watch checks that the robot side
#      is armed by the controller and every state answered, locoman-estop latches an e-stop,
#      and all three stop with status 0.
# Builds what is missing first (scripts/package.sh --arch aarch64 --build-only; the native test
# build for the emulator). Usage: scripts/test-aarch64.sh [--skip-loop]
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

say() { printf '[test-aarch64] %s\n' "$*"; }
die() { printf '[test-aarch64] FAILED: %s\n' "$*" >&2; exit 1; }
# shellcheck source=../deploy/cross-aarch64.sh
. "$root/deploy/cross-aarch64.sh"

target_dir="$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')"
rel="$target_dir/aarch64-unknown-linux-gnu/release"
glib="$libs_cross/usr/lib/aarch64-linux-gnu:$libs_cross/lib/aarch64-linux-gnu"
# The packaged binaries look for liblcm in /usr/lib/locoman; here it is the wheel's.
qemu_arm=(qemu-aarch64 -L /usr/aarch64-linux-gnu -E "LD_LIBRARY_PATH=$lcm_cross/lib:$glib")
arm() { "${qemu_arm[@]}" "$@"; }
binaries=(locoman-robot locoman-controller locoman-teleop locoman-estop locoman-watch locoman-param locoman-report locoman-doctor)

# --- the closed loop, inside the namespace (re-entered by the part below) ------------------------
if [ "${1:-}" = --loop-in-netns ]; then
  [ "${LOCOMAN_NETNS:-}" = 1 ] || die "--loop-in-netns outside a private network namespace"
  emulator_bin="$2"
  url='udpm://239.255.76.67:7799?ttl=0'
  tmp="$(mktemp -d)"
  pids=()
  cleanup() {
    local p
    for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
    rm -rf "$tmp"
  }
  trap cleanup EXIT
  "$emulator_bin" --go1-bind 127.0.0.1:8007 --lcm-url "$url" --pose lying --serial-link "$tmp/serial" \
    >"$tmp/emulator.log" 2>&1 &
  emulator=$!; pids+=("$emulator")
  for _ in $(seq 200); do [ -e "$tmp/serial" ] && break; sleep 0.1; done
  [ -e "$tmp/serial" ] || { cat "$tmp/emulator.log"; die "the emulator made no serial link"; }
  # The arms stay off: qemu-user does not implement the serial port's termios ioctls
  # ("Function not implemented"), so the aarch64 robot side drives the legs (Go1 UDP) alone.
  sed -e "s|/tmp/locoman-emulator-serial|$tmp/serial|" -e '/^\[arms\]/,/^\[/ s/^enabled = true/enabled = false/' \
    robot/config/emulator.toml >"$tmp/robot.toml"
  grep -q '^enabled = false' "$tmp/robot.toml" || die "could not turn the arms off in the emulator's configuration"
  printf '[[step]]\nat = 0\nmode = "stance"\n[[step]]\nat = 30\n' >"$tmp/stance.toml"
  # Started without a function around them, so that $! is qemu itself, which passes SIGINT on.
  "${qemu_arm[@]}" "$rel/locoman-controller" --lcm-url "$url" --scenario "$tmp/stance.toml" >"$tmp/controller.log" 2>&1 &
  controller=$!; pids+=("$controller")
  sleep 1
  "${qemu_arm[@]}" "$rel/locoman-robot" --lcm-url "$url" --config "$tmp/robot.toml" >"$tmp/robot.log" 2>&1 &
  robot=$!; pids+=("$robot")
  # The controller arms the robot side during its stand-up; under qemu that takes a while.
  armed=0
  for _ in $(seq 60); do
    kill -0 "$robot" 2>/dev/null || { cat "$tmp/robot.log"; die "locoman-robot exited early"; }
    if arm "$rel/locoman-watch" --lcm-url "$url" --seconds 1 --controller --expect armed >"$tmp/watch.log" 2>&1; then
      armed=1; break
    fi
  done
  cat "$tmp/watch.log"
  [ "$armed" = 1 ] || { tail -n 20 "$tmp/robot.log" "$tmp/controller.log"; die "the robot side was never armed"; }
  grep -q "% of the states answered" "$tmp/watch.log" || die "locoman-watch saw no answered states"
  arm "$rel/locoman-estop" --lcm-url "$url" >"$tmp/estop.log" 2>&1 || { cat "$tmp/estop.log"; die "locoman-estop"; }
  cat "$tmp/estop.log"
  grep -q "mode ESTOP" "$tmp/estop.log" || die "the e-stop was not confirmed"
  stop() { # pid name: SIGINT, then its exit status must be 0
    kill -INT "$1"
    local code=0
    wait "$1" || code=$?
    [ "$code" = 0 ] || { tail -n 20 "$tmp"/*.log; die "$2 exited with status $code"; }
  }
  stop "$robot" locoman-robot
  stop "$controller" locoman-controller
  stop "$emulator" locoman-emulator
  pids=()
  grep -q "legs (Go1 UDP)" "$tmp/robot.log" || die "locoman-robot printed no start-up report"
  say "closed loop: ok"
  exit 0
fi

skip_loop=0
[ "${1:-}" = --skip-loop ] && skip_loop=1
start=$(date +%s)

# It also installs qemu-user and the cross toolchain where they are missing.
say "building (scripts/package.sh --arch aarch64 --build-only)"
scripts/package.sh --arch aarch64 --build-only

say "1. --help of every packaged binary"
for b in "${binaries[@]}"; do
  file -b "$rel/$b" | grep -q 'ARM aarch64' || die "$b is not an aarch64 executable"
  arm "$rel/$b" --help >/dev/null || die "$b --help"
  printf '  %-20s ok\n' "$b"
done

say "2. codec tests under qemu"
# Optimized as the packaged binaries are, with the package build's settings (scripts/package.sh),
# so that the tests reuse the crates it compiled.
(cross_env && CARGO_PROFILE_RELEASE_DEBUG=false CARGO_PROFILE_RELEASE_STRIP=symbols \
  cargo test --release --locked --quiet --target aarch64-unknown-linux-gnu -p lcm-codec -p locoman-types)

if [ "$skip_loop" = 0 ]; then
  say "3. closed loop: x86_64 emulator, aarch64 robot side and controller"
  # The emulator (MuJoCo) is the host's: the one of the native test build (a no-op after
  # scripts/test.sh, which runs this suite after its tests).
  cargo test --workspace --no-run --locked --quiet
  CARGO_NET_OFFLINE=true scripts/netns.sh "$0" --loop-in-netns "$target_dir/debug/locoman-emulator"
fi
say "all passed in $(( $(date +%s) - start )) s"

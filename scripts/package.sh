#!/usr/bin/env bash
# Builds the Debian packages of the stack for the robot's onboard PC (deploy/README.md):
#   scripts/package.sh                   both architectures
#   scripts/package.sh --arch aarch64    one (x86_64 or aarch64)
# and prints the path of each .deb: <target dir>/deb/locoman_<version>_<amd64|arm64>.deb.
#
# Installs what is missing first, like scripts/setup.sh (which it runs), and is quick when
# nothing is: the apt packages (cross linker, patchelf), cargo-deb in .deps/cargo-deb, and for
# aarch64 the cross toolchain in .deps/ (see the aarch64 section below). Set LOCOMAN_SKIP_APT=1
# to skip the apt steps, LOCOMAN_REFRESH_CROSS=1 to fetch the newest Debian compiler again.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

say() { printf '[package] %s\n' "$*"; }
die() { printf '[package] error: %s\n' "$*" >&2; exit 1; }

usage() {
  sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'
  cat <<'EOF'

Options:
  --arch x86_64|aarch64|all   what to build (default: all)
  --build-only                build and stage, make no .deb (used by scripts/test-aarch64.sh)
  --profile test              x86_64 only: package the workspace's test-profile binaries (what
                              scripts/test.sh has built already; optimized, stripped here) into
                              <target dir>/deb-test/, for the deploy test; not for robots
  -h, --help                  this text
EOF
}

arch=all
build_only=0
profile=release
while [ $# -gt 0 ]; do
  case "$1" in
    --profile) [ $# -ge 2 ] || die "--profile needs a value"; profile="$2"; shift ;;
    --arch) [ $# -ge 2 ] || die "--arch needs a value"; arch="$2"; shift ;;
    --arch=*) arch="${1#--arch=}" ;;
    --build-only) build_only=1 ;;
    -h | --help) usage; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
  shift
done
case "$arch" in
  x86_64 | aarch64) arches=("$arch") ;;
  all) arches=(x86_64 aarch64) ;;
  *) die "--arch must be x86_64, aarch64 or all, not '$arch'" ;;
esac
[ "$(uname -m)" = x86_64 ] || die "this script builds on an x86_64 Debian host"
case "$profile" in
  release) ;;
  test) [ "${arches[*]}" = x86_64 ] || die "--profile test packages x86_64 only (--arch x86_64)" ;;
  *) die "--profile must be release or test, not '$profile'" ;;
esac

# The packaged crates; deploy/Cargo.toml lists what goes where.
crates=(-p locoman-hardware -p locoman-controller -p locoman-operator -p locoman-report -p locoman-doctor)
# Stripped at link time (no target `strip` needed) and without debug info: the packages carry
# no debug symbols.
export CARGO_PROFILE_RELEASE_DEBUG=false CARGO_PROFILE_RELEASE_STRIP=symbols

target_dir="$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')"
deps="$root/.deps"
mkdir -p "$deps"

# --- set-up ------------------------------------------------------------------------------------
"$root/scripts/setup.sh"
site="$("$root/.venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"

sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
apt_install() {
  local missing=() p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ "${#missing[@]}" -gt 0 ] || return 0
  [ "${LOCOMAN_SKIP_APT:-0}" != "1" ] || die "missing apt packages: ${missing[*]} (LOCOMAN_SKIP_APT=1 is set)"
  say "installing system packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
}
apt_install patchelf dpkg-dev help2man
if [[ " ${arches[*]} " == *" aarch64 "* ]]; then
  apt_install gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user
fi

# cargo-deb, pinned, in .deps/cargo-deb (not in ~/.cargo).
cargo_deb_version=3.8.0
cargo_deb="$deps/cargo-deb/bin/cargo-deb"
if ! "$cargo_deb" --version 2>/dev/null | grep -qF "$cargo_deb_version"; then
  say "installing cargo-deb $cargo_deb_version into .deps/cargo-deb"
  CARGO_INSTALL_ROOT="$deps/cargo-deb" CARGO_TARGET_DIR="$deps/cargo-deb/build" \
    cargo install --quiet --locked --version "$cargo_deb_version" cargo-deb
  rm -rf "$deps/cargo-deb/build"
fi

# --- aarch64: the cross toolchain (deploy/cross-aarch64.sh) --------------------------------------
# shellcheck source=../deploy/cross-aarch64.sh
. "$root/deploy/cross-aarch64.sh"

# --- the lcm-spy jar (the same for both architectures) -------------------------------------------
# Java classes of lcm-types/lcm/*.lcm from the official lcm-gen -j, compiled against the wheel's
# lcm.jar for its Java version (8), as scripts/spy.sh does for the local lcm-spy.
jar_stage="$target_dir/deb-stage"
build_jar() {
  local jar="$jar_stage/locoman-types.jar"
  if [ -f "$jar" ] && [ -z "$(find "$root/lcm-types/lcm" -name '*.lcm' -newer "$jar")" ]; then
    return 0
  fi
  say "building the lcm-spy types jar"
  rm -rf "$jar_stage/java" "$jar_stage/classes" && mkdir -p "$jar_stage/java" "$jar_stage/classes"
  "$site/bin/lcm-gen" -j --jpath "$jar_stage/java" "$root"/lcm-types/lcm/*.lcm
  mapfile -t sources < <(find "$jar_stage/java" -name '*.java' | sort)
  javac -nowarn -Xlint:-options --release 8 -encoding UTF-8 -cp "$site/share/java/lcm.jar" \
    -d "$jar_stage/classes" "${sources[@]}"
  jar cf "$jar.tmp" -C "$jar_stage/classes" .
  mv -f "$jar.tmp" "$jar"
}

# --- manual pages, from each binary's --help ----------------------------------------------------
binaries=(locoman-robot locoman-controller locoman-teleop locoman-estop locoman-watch locoman-param locoman-report locoman-doctor)
declare -A whatis=(
  [locoman-robot]="LocoMan robot side: joint PD, safety modes, command watchdog"
  [locoman-controller]="LocoMan controller: state machine, estimation, whole-body control"
  [locoman-teleop]="LocoMan teleoperation from the keyboard or a gamepad"
  [locoman-estop]="LocoMan software e-stop"
  [locoman-watch]="watch the LocoMan robot side and controller on LCM"
  [locoman-param]="read and change LocoMan controller parameters live over LCM"
  [locoman-report]="LocoMan run report from an LCM log"
  [locoman-doctor]="check a machine's set-up for running LocoMan"
)
version="$(cargo metadata --format-version 1 --no-deps | python3 -c 'import json,sys; print(next(p["version"] for p in json.load(sys.stdin)["packages"] if p["name"] == "locoman"))')"
# man_pages RELEASE_DIR COMMAND...: runs each binary through COMMAND (qemu for aarch64).
man_pages() {
  local rel="$1"; shift
  local run="$rel/deb-extra/run" man="$rel/deb-extra/man" b
  rm -rf "$run" "$man" && mkdir -p "$run" "$man"
  for b in "${binaries[@]}"; do
    # help2man names the page after the program it runs: a wrapper of the same name.
    printf '#!/bin/sh\nexec %s "%s" "$@"\n' "$*" "$rel/$b" >"$run/$b"
    chmod 755 "$run/$b"
    help2man --no-info --no-discard-stderr --version-string="$version" -n "${whatis[$b]}" \
      -o "$man/$b.1" "$run/$b"
    gzip -9nf "$man/$b.1"
  done
}

# --- build and package one architecture ----------------------------------------------------------
package() {
  local a="$1" triple="$1-unknown-linux-gnu" lcm_lib
  say "building for $triple"
  if [ "$a" = aarch64 ]; then
    ensure_rust_cross
    ensure_lcm_cross
    ensure_libs_cross
    (cross_env && cargo build --release --locked --target "$triple" "${crates[@]}")
    lcm_lib="$lcm_cross/lib"
  elif [ "$profile" = test ]; then
    # The binaries the tests ran: `cargo test --workspace` builds them (a no-op after
    # scripts/test.sh). A `cargo build -p …` would unify features differently and relink them.
    cargo test --workspace --no-run --locked --quiet
    lcm_lib="$site/lib"
  else
    cargo build --release --locked --target "$triple" "${crates[@]}"
    lcm_lib="$site/lib"
  fi
  local rel="$target_dir/$triple/release" deb_target_dir="$target_dir" deb_out="$target_dir/deb"
  if [ "$profile" = test ]; then
    # Copies of the test-profile binaries, stripped, where cargo-deb looks when its target
    # directory is deb-test/: the originals stay as the tests use them.
    deb_target_dir="$target_dir/deb-test"
    deb_out="$deb_target_dir"
    rel="$deb_target_dir/$triple/release"
    mkdir -p "$rel"
    local t
    for t in "${binaries[@]}"; do
      cp -f "$target_dir/debug/$t" "$rel/$t"
      strip "$rel/$t"
    done
  fi
  # The packaged liblcm, the one the binaries were linked against (deploy/README.md).
  local so
  so="$(basename "$(readlink -f "$lcm_lib/liblcm.so")")"
  mkdir -p "$rel/deb-extra"
  cp -f "$lcm_lib/$so" "$rel/deb-extra/liblcm.so.1"
  cp -f "$jar_stage/locoman-types.jar" "$rel/deb-extra/"
  # The build's run path points at the wheel; the installed binaries find liblcm in
  # /usr/lib/locoman. Rewriting an existing run path is idempotent.
  local b
  for b in "${binaries[@]}"; do
    [ -f "$rel/$b" ] || continue
    if [[ "$(readelf -d "$rel/$b")" == *"Shared library: [liblcm.so"* ]]; then
      patchelf --set-rpath /usr/lib/locoman "$rel/$b"
    else
      patchelf --remove-rpath "$rel/$b"
    fi
  done
  [ "$build_only" = 0 ] || return 0
  if [ "$a" = aarch64 ]; then
    man_pages "$rel" qemu-aarch64 -L /usr/aarch64-linux-gnu -E \
      "LD_LIBRARY_PATH=$lcm_lib:$libs_cross/usr/lib/aarch64-linux-gnu:$libs_cross/lib/aarch64-linux-gnu"
  else
    man_pages "$rel" env "LD_LIBRARY_PATH=$lcm_lib"
  fi
  mkdir -p "$deb_out"
  local log out
  log="$(CARGO_TARGET_DIR="$deb_target_dir" "$cargo_deb" -p locoman --target "$triple" --no-build \
    --no-strip --multiarch none -o "$deb_out/" 2>&1)" || die "cargo-deb failed:"$'\n'"$log"
  out="$(tail -n 1 <<<"$log")"
  [ -f "$out" ] || die "cargo-deb made no package:"$'\n'"$log"
  debs+=("$out")
}

debs=()
build_jar
for a in "${arches[@]}"; do package "$a"; done
for d in "${debs[@]}"; do say "$d ($(du -h "$d" | cut -f1))"; done

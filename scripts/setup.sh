#!/usr/bin/env bash
# Installs what the project needs and is missing; quick when nothing is missing.
#   - Debian/Ubuntu packages (apt): libclang for bindgen, glib for liblcm, a JDK for the lcm-spy jar,
#     EGL with Mesa's software driver for headless MuJoCo pictures (locoman-sim --snapshot),
#     iproute2/util-linux for the private network namespaces the tests use, systemd-analyze
#     for the check of the package's service units.
#   - .venv/ with the pinned Python wheels: lcm (C library, lcm-gen, lcm-spy), mujoco, dynamixel-sdk.
#   - .deps/mujoco/lib: the link folder mujoco-rs wants (libmujoco.so + libmujoco.so.<version>).
# Safe to run any number of times. Set LOCOMAN_SKIP_APT=1 to skip the apt step.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

say() { printf '[setup] %s\n' "$*"; }

# One set-up at a time: two at once (test.sh and run-sim.sh, say) would create .venv and install
# into it together and can leave it half made ("No module named pip"). The second waits here,
# then finds everything in place. flock comes with util-linux, which the apt step below installs
# where it is missing.
mkdir -p "$root/.deps"
if command -v flock >/dev/null 2>&1; then
  exec 9>"$root/.deps/setup.lock"
  if ! flock -n 9; then
    say "waiting for another set-up to finish"
    flock 9
  fi
fi

# --- system packages --------------------------------------------------------------------------
apt_packages=(libclang-dev libglib2.0-0 pkg-config iproute2 util-linux python3-venv libegl1 libgl1-mesa-dri fonts-dejavu-core)
# The run videos' encoder (locoman-replay pipes frames to ffmpeg), and a virtual display for the
# viewer's test (locoman-sim --viewer under Xvfb; xauth for xvfb-run).
apt_packages+=(ffmpeg xvfb xauth)
command -v javac >/dev/null 2>&1 || apt_packages+=(default-jdk-headless)
# systemd-analyze, for the check of the package's units (deploy/tests); no service is started.
command -v systemd-analyze >/dev/null 2>&1 || apt_packages+=(systemd)
command -v cc >/dev/null 2>&1 || apt_packages+=(build-essential)

missing=()
for p in "${apt_packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ] && [ "${LOCOMAN_SKIP_APT:-0}" != "1" ]; then
  say "installing system packages: ${missing[*]}"
  sudo_cmd=()
  [ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# --- Python wheels in .venv -------------------------------------------------------------------
requirements="$root/scripts/requirements.txt"
stamp="$root/.venv/.locoman-requirements"
if [ ! -x "$root/.venv/bin/python" ]; then
  say "creating .venv"
  python3 -m venv "$root/.venv"
fi
if ! cmp -s "$requirements" "$stamp"; then
  say "installing Python wheels from scripts/requirements.txt"
  "$root/.venv/bin/python" -m pip install -q --disable-pip-version-check -r "$requirements"
  cp "$requirements" "$stamp"
fi

site="$("$root/.venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"

# --- the LCM prefix inside the wheel ------------------------------------------------------------
# The lcm wheel installs a whole prefix into site-packages: lib/liblcm.so, include/lcm/, bin/lcm-gen,
# bin/lcm-spy and share/java/lcm.jar. lcm/build.rs finds it there.
lcm_prefix="$site"
for f in include/lcm/lcm.h lib/liblcm.so bin/lcm-gen share/java/lcm.jar; do
  [ -e "$lcm_prefix/$f" ] || { say "error: $lcm_prefix/$f not found (is the lcm wheel installed?)"; exit 1; }
done

# --- MuJoCo link folder -------------------------------------------------------------------------
mj_lib="$(ls "$site"/mujoco/libmujoco.so.* 2>/dev/null | head -n 1 || true)"
[ -n "$mj_lib" ] || { say "error: libmujoco.so.* not found in $site/mujoco"; exit 1; }
mkdir -p "$root/.deps/mujoco/lib"
ln -sfn "$mj_lib" "$root/.deps/mujoco/lib/$(basename "$mj_lib")"
ln -sfn "$mj_lib" "$root/.deps/mujoco/lib/libmujoco.so"

say "ok: lcm prefix $lcm_prefix; mujoco $(basename "$mj_lib")"

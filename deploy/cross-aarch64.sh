# The aarch64 cross toolchain of the packages, in .deps/; sourced by scripts/package.sh and
# scripts/test-aarch64.sh, which define `root`, `say` and `die` first.
#
# The project's machines reach package registries only, so rustup cannot fetch a target's
# standard library. The compiler comes from Debian instead: the rustc-web build of this Debian
# release (kept current in its security suite, for building the browsers there) with its x86_64
# and arm64 standard libraries of exactly the same version, unpacked into .deps/rust-aarch64. A
# private apt configuration in .deps/apt-cross adds the arm64 package lists of the same suites
# without touching the system's. From there too: glib for arm64 (.deps/aarch64-libs), which
# liblcm needs at link and run time. liblcm itself comes from the official lcm wheel for
# manylinux aarch64 (.deps/lcm-aarch64); lcm/build.rs takes it through LCM_PREFIX.
#
#   ensure_rust_cross ensure_lcm_cross ensure_libs_cross   install what is missing
#   cross_env                                              export the cargo environment

deps="$root/.deps"
cross_apt="$deps/apt-cross"
rust_cross="$deps/rust-aarch64"
lcm_cross="$deps/lcm-aarch64"
libs_cross="$deps/aarch64-libs"
lcm_cross_version=1.5.1 # the last release with a manylinux aarch64 wheel

cross_apt_setup() {
  [ -z "${cross_apt_ready:-}" ] || return 0
  # shellcheck disable=SC1091
  . /etc/os-release
  [ "${ID:-}" = debian ] && [ -n "${VERSION_CODENAME:-}" ] \
    || die "the aarch64 compiler is taken from Debian's own suites: this host is not Debian"
  local suite="$VERSION_CODENAME" keyring=/usr/share/keyrings/debian-archive-keyring.gpg
  mkdir -p "$cross_apt"/{lists/partial,archives/partial,parts,preferences.d,debs}
  cat >"$cross_apt/sources.list" <<EOF
deb [arch=amd64,arm64 signed-by=$keyring] http://deb.debian.org/debian $suite main
deb [arch=amd64,arm64 signed-by=$keyring] http://deb.debian.org/debian $suite-updates main
deb [arch=amd64,arm64 signed-by=$keyring] http://deb.debian.org/debian-security $suite-security main
EOF
  cat >"$cross_apt/apt.conf" <<EOF
Dir::State "$cross_apt";
Dir::State::Lists "$cross_apt/lists";
Dir::State::status "$cross_apt/status";
Dir::Cache "$cross_apt";
Dir::Cache::Archives "$cross_apt/archives";
Dir::Etc::SourceList "$cross_apt/sources.list";
Dir::Etc::SourceParts "$cross_apt/parts";
Dir::Etc::Parts "$cross_apt/parts";
Dir::Etc::Preferences "$cross_apt/preferences";
Dir::Etc::PreferencesParts "$cross_apt/preferences.d";
APT::Architecture "amd64";
APT::Architectures { "amd64"; "arm64"; };
APT::Sandbox::User "root";
EOF
  touch "$cross_apt/status"
  say "updating the private apt lists in .deps/apt-cross ($suite, amd64 + arm64)"
  APT_CONFIG="$cross_apt/apt.conf" apt-get update -qq
  cross_apt_ready=1
}
cross_apt() { APT_CONFIG="$cross_apt/apt.conf" "$@"; }
candidate() { cross_apt apt-cache policy "$1" | sed -n 's/^  Candidate: //p'; }
# Downloads the given packages (name:arch=version) into .deps/apt-cross/debs and unpacks them.
fetch_debs() {
  local dest="$1"; shift
  rm -rf "$cross_apt/debs" && mkdir -p "$cross_apt/debs"
  (cd "$cross_apt/debs" && cross_apt apt-get download -qq "$@")
  local f
  for f in "$cross_apt"/debs/*.deb; do dpkg-deb -x "$f" "$dest"; done
  rm -rf "$cross_apt/debs"
}

ensure_rust_cross() {
  local stamp="$rust_cross/.locoman-version"
  if [ -f "$stamp" ] && [ "${LOCOMAN_REFRESH_CROSS:-0}" != 1 ] \
    && "$rust_cross/usr/bin/rustc" --print target-libdir --target aarch64-unknown-linux-gnu >/dev/null 2>&1; then
    return 0
  fi
  cross_apt_setup
  local rustc_pkg=rustc-web std_pkg=libstd-rust-web v
  v="$(candidate libstd-rust-web-dev:arm64)"
  if [ -z "$v" ] || [ "$v" = "(none)" ]; then # a Debian release without rustc-web (trixie on)
    rustc_pkg=rustc std_pkg=libstd-rust v="$(candidate libstd-rust-dev:arm64)"
  fi
  [ -n "$v" ] && [ "$v" != "(none)" ] || die "no arm64 Rust standard library in Debian's $VERSION_CODENAME"
  [ "$(candidate "$rustc_pkg")" = "$v" ] || die "$rustc_pkg $(candidate "$rustc_pkg") does not match $std_pkg-dev:arm64 $v"
  # The runtime package of the compiler (librustc_driver) is libstd-rust[-web]-<major.minor>.
  local mm
  mm="$(echo "$v" | sed -E 's/^([0-9]+\.[0-9]+).*/\1/')"
  local llvm
  llvm="$(cross_apt apt-cache show "$std_pkg-$mm=$v" | sed -n 's/^Depends: .*\(libllvm[0-9]*\).*/\1/p' | head -n 1)"
  say "unpacking Debian's $rustc_pkg $v (x86_64 host, aarch64 standard library) into .deps/rust-aarch64"
  rm -rf "$rust_cross" && mkdir -p "$rust_cross"
  fetch_debs "$rust_cross" "$rustc_pkg=$v" "$std_pkg-$mm=$v" "$std_pkg-dev=$v" "$std_pkg-dev:arm64=$v" ${llvm:+"$llvm"}
  # Debian's rustc finds librustc_driver and libLLVM in /usr/lib/x86_64-linux-gnu; here they
  # are beside it, so the compiler gets a relative run path instead of an LD_LIBRARY_PATH that
  # every process it starts (the linker, build scripts) would inherit.
  patchelf --set-rpath '$ORIGIN/../lib/x86_64-linux-gnu' "$rust_cross/usr/bin/rustc" "$rust_cross/usr/bin/rustdoc"
  for f in "$rust_cross"/usr/lib/x86_64-linux-gnu/librustc_driver-*.so; do patchelf --set-rpath '$ORIGIN' "$f"; done
  "$rust_cross/usr/bin/rustc" --print target-libdir --target aarch64-unknown-linux-gnu >/dev/null \
    || die "the unpacked rustc does not run"
  echo "$rustc_pkg $v" >"$stamp"
}

ensure_lcm_cross() {
  if [ -f "$lcm_cross/include/lcm/lcm.h" ] && [ -e "$lcm_cross/lib/liblcm.so" ] \
    && grep -q "LCM_VERSION_PATCH ${lcm_cross_version##*.}$" "$lcm_cross/include/lcm/lcm_version.h"; then
    return 0
  fi
  say "fetching the official lcm $lcm_cross_version wheel for manylinux aarch64 into .deps/lcm-aarch64"
  local tmp
  tmp="$(mktemp -d)"
  # The C library in it does not depend on the Python version; one is named to pick one wheel.
  "$root/.venv/bin/python" -m pip download -q --disable-pip-version-check --no-deps \
    --only-binary=:all: --platform manylinux2014_aarch64 --python-version 3.11 \
    -d "$tmp" "lcm==$lcm_cross_version"
  rm -rf "$lcm_cross" && mkdir -p "$lcm_cross"
  python3 -m zipfile -e "$tmp"/lcm-*.whl "$lcm_cross"
  rm -rf "$tmp"
  [ -f "$lcm_cross/include/lcm/lcm.h" ] && [ -e "$lcm_cross/lib/liblcm.so" ] || die "unexpected lcm wheel layout"
}

ensure_libs_cross() {
  [ -e "$libs_cross/usr/lib/aarch64-linux-gnu/libglib-2.0.so.0" ] && return 0
  cross_apt_setup
  say "unpacking glib for arm64 (liblcm's dependency) into .deps/aarch64-libs"
  rm -rf "$libs_cross" && mkdir -p "$libs_cross"
  fetch_debs "$libs_cross" libglib2.0-0:arm64 libpcre2-8-0:arm64
}

# The environment of a cargo command for aarch64: Debian's compiler, the cross linker, and
# qemu as the runner of test binaries.
cross_env() {
  local glib="$libs_cross/usr/lib/aarch64-linux-gnu:$libs_cross/lib/aarch64-linux-gnu"
  export RUSTC="$rust_cross/usr/bin/rustc" RUSTDOC="$rust_cross/usr/bin/rustdoc"
  export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
  export CC_aarch64_unknown_linux_gnu=aarch64-linux-gnu-gcc
  # liblcm.so names libglib-2.0.so.0: the linker checks it, from here (not the host's x86_64 one).
  export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUSTFLAGS="-C link-arg=-Wl,-rpath-link,${glib//:/ -C link-arg=-Wl,-rpath-link,}"
  # Test binaries run under qemu with the cross C library and glib, and liblcm by their rpath.
  export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu -E LD_LIBRARY_PATH=$glib"
  export LCM_PREFIX="$lcm_cross"
}


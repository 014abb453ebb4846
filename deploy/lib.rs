//! The Debian package `locoman` of the stack, for the robot's onboard PC (amd64 and arm64).
//!
//! This crate has no code: its `Cargo.toml` holds the package's metadata for cargo-deb (what is
//! installed where, the dependencies, the systemd units, the maintainer scripts), and its
//! tests check the files that go in without building the package (`tests/package_files.rs`).
//! The packages are built by `scripts/package.sh` and the arm64 one is tested under qemu by
//! `scripts/test-aarch64.sh`; `deploy/README.md` describes both, the contents and their use:
//!
//! ```sh
//! scripts/package.sh          # target/deb/locoman_<version>_amd64.deb and _arm64.deb
//! ```
